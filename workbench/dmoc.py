"""Placeholder: the DMOC module is being written (issue 2)."""


class Arm:  # pragma: no cover - placeholder
    pass


class DMOCProblem:  # pragma: no cover - placeholder
    pass


class TransferSolution:  # pragma: no cover - placeholder
    pass


def build_dmoc(*args, **kwargs):  # pragma: no cover - placeholder
    raise NotImplementedError
