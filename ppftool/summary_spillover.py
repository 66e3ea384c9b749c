"""What ``show`` reports of a whole-band report (``spillover/`` in ``/design`` and in each of
``/discretize``'s predictions): the per-mode table, the largest amplification and the modes it
lifts, and the feedthrough compensation the loop runs with."""

import numpy as np

#: ``show`` names a mode as amplified when its peak rises by more than this, dB.
AMPLIFIED_DB = 0.5

SPILLOVER_COLUMNS = (
    "freq_hz",
    "targeted",
    "zeta_open",
    "zeta_closed",
    "peak_change_db",
    "change_at_mode_db",
)


def spillover_summary(group: dict) -> dict:
    """``show --json`` keys of a group holding a whole-band report.

    ``spillover`` (rows ``freq_hz, targeted, zeta_open, zeta_closed, peak_change_db,
    change_at_mode_db``), ``max_amplification_db``, ``max_amplification_hz``; all ``None`` for a
    file written before the report existed.
    """
    if "spillover" not in group:
        return {"spillover": None, "max_amplification_db": None, "max_amplification_hz": None}
    table = group["spillover"]
    count = len(table.get("freq_hz", ()))
    rows = [
        {
            key: bool(table[key][i]) if key == "targeted" else float(table[key][i])
            for key in SPILLOVER_COLUMNS
        }
        for i in range(count)
    ]
    return {
        "spillover": rows,
        "max_amplification_db": float(group["max_amplification_db"]),
        "max_amplification_hz": float(group["max_amplification_hz"]),
    }


def _signed(value: float) -> str:
    return "" if value is None or not np.isfinite(value) else f"{value:+.1f}"


def spillover_text(summary: dict, indent: str = "") -> str:
    """The report as text: the largest amplification, the amplified modes, and the table."""
    rows = summary.get("spillover")
    if rows is None:
        return ""
    hz = summary["max_amplification_hz"]
    where = "at DC" if hz == 0 else f"at {hz:.4g} Hz"
    lines = [
        f"{indent}whole band: largest amplification {summary['max_amplification_db']:+.1f} dB "
        f"{where} (of the sensor reading)"
    ]
    amplified = [r for r in rows if r["peak_change_db"] > AMPLIFIED_DB]
    if amplified:
        lines.append(
            f"{indent}AMPLIFIED: "
            + ", ".join(
                f"mode {r['freq_hz']:.4g} Hz peak {_signed(r['peak_change_db'])} dB"
                for r in amplified
            )
        )
    lines.append(f"{indent}mode Hz  targeted  zeta open  zeta closed  peak dB  sine at mode dB")
    for r in rows:
        closed = f"{r['zeta_closed']:.4f}" if np.isfinite(r["zeta_closed"]) else ""
        lines.append(
            f"{indent}{r['freq_hz']:7.2f}  {'yes' if r['targeted'] else '':>8}  "
            f"{r['zeta_open']:9.4f}  {closed:>11}  {_signed(r['peak_change_db']):>7}  "
            f"{_signed(r['change_at_mode_db']):>15}"
        )
    return "\n".join(lines)
