"""What ``reproduce`` writes: the study's runs, the summary and the figures (§III).

* :mod:`~workbench.report.results` — :func:`run_study`, :class:`StudyResult`, the
  comparison and the summary files;
* :mod:`~workbench.report.problems` — what went wrong in a closed loop
  (:func:`run_problems`) and in every run of a summary (:func:`all_problems`);
* :mod:`~workbench.report.figures` — Fig. 2, the energy figure, Figs. 3-5;
* :mod:`~workbench.report.summary_text` — the summary's prose and Markdown;
* :mod:`~workbench.report.output_feedback` — the output-feedback section of the summary;
* :mod:`~workbench.report.plate` — a plate study (issue 25): its runs from every
  candidate, "does moving pay?", its summary and figures.

It imports :mod:`workbench.plots`, :mod:`workbench.policy` and the subpackages below them.
"""

from workbench.report.figures import (
    DMOC_FIGURES,
    ENERGY_OSCILLATOR,
    STUDY_FIGURES,
    dmoc_figure,
    dmoc_png,
    energy_figure,
    fig2_transfer,
    import_plotting,
    png_bytes,
    render_dmoc_figure,
    render_study_figure,
    save_png,
    study_figure,
    study_figures,
    transfer_positions,
    write_dmoc_figures,
)
from workbench.report.plate import (
    PLATE_FIGURES,
    PlateResult,
    plate_comparison,
    plate_study,
    run_plate,
)
from workbench.report.problems import (
    GROWTH_FLOOR,
    GROWTH_TOLERANCE,
    GROWTH_WINDOW,
    STABILIZED_FRACTION,
    VIOLATION_TOLERANCE,
    all_problems,
    run_problems,
)
from workbench.report.results import (
    WEIGHT_SWEEP,
    StudyResult,
    assemble,
    binding_run,
    collect,
    comparison,
    differs_from_paper,
    first_decision_by_weight,
    first_prediction,
    prepared,
    reference_scenarios,
    run_study,
    study_run,
    study_runs,
    summarize,
    unstable_nodes,
    write_summary,
)
from workbench.report.summary_text import explain, problems_paragraph, scenario_line

__all__ = [
    "DMOC_FIGURES",
    "ENERGY_OSCILLATOR",
    "GROWTH_FLOOR",
    "GROWTH_TOLERANCE",
    "GROWTH_WINDOW",
    "PLATE_FIGURES",
    "PlateResult",
    "STABILIZED_FRACTION",
    "STUDY_FIGURES",
    "VIOLATION_TOLERANCE",
    "WEIGHT_SWEEP",
    "StudyResult",
    "all_problems",
    "assemble",
    "binding_run",
    "collect",
    "comparison",
    "differs_from_paper",
    "dmoc_figure",
    "dmoc_png",
    "energy_figure",
    "explain",
    "fig2_transfer",
    "first_decision_by_weight",
    "first_prediction",
    "import_plotting",
    "plate_comparison",
    "plate_study",
    "png_bytes",
    "prepared",
    "problems_paragraph",
    "reference_scenarios",
    "render_dmoc_figure",
    "render_study_figure",
    "run_plate",
    "run_problems",
    "run_study",
    "save_png",
    "scenario_line",
    "study_figure",
    "study_figures",
    "study_run",
    "study_runs",
    "summarize",
    "transfer_positions",
    "unstable_nodes",
    "write_dmoc_figures",
    "write_summary",
]
