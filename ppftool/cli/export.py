"""``ppftool export``: a stage file's FRF, records, plants, controller or run as CSV, ``.mat``
or UFF 58 for other tools."""


def export(file: str = "-"):
    """Write a stage file's results in a format other tools read (CSV, .mat, UFF 58)."""
    raise NotImplementedError
