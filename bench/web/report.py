"""The text of the study app benchmark's two BENCHMARKS.md sections, from the parts' figures: ``web`` (load,
capacity, kill, malformed: one row each that ran) and ``web_export`` (tick lateness quiet and while exporting)."""

from __future__ import annotations


def reliability_section(figures: dict) -> str | None:
    """Section ``web``: a table row for each of load, capacity, kill and malformed in ``figures``; ``None`` when
    none of them ran."""
    rows = []
    if "load" in figures:
        lo = figures["load"]
        rows.append(
            f"| {lo['bots']} bots at real time (10 Hz) for {lo['seconds']:g} s, {lo['ticks']} ticks | {lo['dropped']} dropped; tick lateness p50 {lo['p50_ms']:.1f} ms, p99 {lo['p99_ms']:.1f} ms, max {lo['max_ms']:.1f} ms (load average {lo['load_average'][0]}) | 16 bots: 0 dropped, p99 < 20 ms |"
        )  # noqa: E501
    if "capacity" in figures:
        ca = figures["capacity"]
        steps = ", ".join(f"{r['bots']}: {r['p99_ms']:.1f}" for r in ca["runs"])
        rows.append(
            f"| the most real-time bots at p99 < 50 ms (bots: p99 ms) | {ca['most_at_p99_50ms']} ({steps}; load average {ca['load_average'][0]}) | report it |"
        )  # noqa: E501
    if "kill" in figures:
        ki = figures["kill"]
        rows.append(
            f"| SIGKILL mid-trial and restart, {ki['kills']} times ({ki['kills_mid_trial']} at a tick >= 3 of a trial), 2 bots at a time, {ki['seconds']:g} s | {ki['participants_complete']} participants complete, {ki['trials']} trials, {ki['lost']} lost or changed, {ki['duplicated']} duplicated, integrity ok {ki['integrity_ok']}/{ki['kills']}; restart {ki['restart_s']:.1f} s median (load average {ki['load_average'][0]}) | 100 repetitions: 0 lost, 0 duplicated |"
        )  # noqa: E501
    if "malformed" in figures:
        ma = figures["malformed"]
        rows.append(
            f"| {ma['socket_messages']} malformed socket messages or tokens + {ma['http_requests']} malformed HTTP requests | {ma['server_errors']} server errors (5xx / 1011), {ma['participants_written']} participants and {ma['trials_written']} trials written, integrity {ma['integrity']}; closes {ma['close_codes']}, statuses {ma['statuses']} | 1,000: 0 server errors |"
        )  # noqa: E501
    if not rows:
        return None
    return (
        "| measurement | result | issue 14's target |\n|---|---|---|\n"
        + "\n".join(rows)
        + """

Lateness is measured at the bot (all bots in one process beside the server, on a 2-core machine shared
with other jobs): when tick k of a trial arrives, compared with tick 0's arrival + k x 100 ms.
"""
    )


def _ms(value: float) -> str:
    """A lateness figure for a table cell; ``-`` where no tick was timed (NaN)."""
    return "-" if value != value else f"{value:.1f} ms"


def export_section(ex: dict) -> str:
    """Section ``web_export`` from the export part's figures (:func:`bench.web.export.export_load`)."""
    qu, du = ex["quiet"], ex["exporting"]
    return f"""| | ticks timed | tick lateness p50 | p99 | max |
|---|---|---|---|---|
| quiet (from 1/6 of the run until the first export was asked) | {qu["ticks_timed"]} | {_ms(qu["p50_ms"])} | {_ms(qu["p99_ms"])} | {_ms(qu["max_ms"])} |
| exporting (`GET /api/export` back to back) | {du["ticks_timed"]} | {_ms(du["p50_ms"])} | {_ms(du["p99_ms"])} | {_ms(du["max_ms"])} |

{ex["bots"]} bots at real time (10 Hz) for {ex["seconds"]:g} s on a database that {ex["prefill_participants"]} bots had
filled first ({ex["trials_in_database"]} trials at the end); in the second half {ex["exports"]} exports were built and downloaded
({ex["export_mb"]} MB each, {ex["export_s_median"]:.1f} s median; {ex["refused_429"]} asked while one was being built: 429).
{ex["dropped"]} ticks dropped. Load average {ex["load_average"][0]} at the end. The export is built in a process of its
own (`store/export_process.py`), so the server's event loop keeps the ticks' pace; both rows come from one run.
"""  # noqa: E501
