"""What ``reproduce`` writes: the study's runs, the summary and the figures (§III).

* :mod:`~workbench.report.results` — :func:`run_study`, :class:`StudyResult`, the
  comparison and the summary files;
* :mod:`~workbench.report.figures` — Fig. 2, the energy figure, Figs. 3-5;
* :mod:`~workbench.report.summary_text` — the summary's prose and Markdown;
* :mod:`~workbench.report.output_feedback` — the output-feedback section of the summary.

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
from workbench.report.results import (
    WEIGHT_SWEEP,
    StudyResult,
    assemble,
    binding_run,
    collect,
    comparison,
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
from workbench.report.summary_text import explain

__all__ = [
    "DMOC_FIGURES",
    "ENERGY_OSCILLATOR",
    "STUDY_FIGURES",
    "WEIGHT_SWEEP",
    "StudyResult",
    "assemble",
    "binding_run",
    "collect",
    "comparison",
    "dmoc_figure",
    "dmoc_png",
    "energy_figure",
    "explain",
    "fig2_transfer",
    "first_decision_by_weight",
    "first_prediction",
    "import_plotting",
    "png_bytes",
    "prepared",
    "reference_scenarios",
    "render_dmoc_figure",
    "render_study_figure",
    "run_study",
    "save_png",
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
