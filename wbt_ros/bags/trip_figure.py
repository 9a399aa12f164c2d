"""``wbt replay BAG --plot F.png``: a trip as a figure, with the CSV of what it plots.

Three panels over time (x = seconds since the bag's first input message, its log time; the
prior is drawn just before 0):

* the belief after each message: means of w (the rider's well-being), t (trust) and wO (the
  other road user's well-being), on [0, 1], each with a +-1 sd band;
* the events: one lane per kind (contributor, the other road user's action, the rider's stated
  intention, the scooter's action, self-reports), yield as a green triangle up, unyield as a
  red triangle down, each labelled with its other road user when it names one (typed events;
  the default one, id ``''``, is not labelled), rejected messages crossed out with the node's
  reason beside them;
* each recommendation the node publishes (the prior's and every ``recommendation_due`` row):
  a bar of the expected-utility gap EU(yield) - EU(unyield), green when it recommends yield.

The numbers come from the offline replay (:func:`.replay.replay_offline`), so the figure shows
what the node would have published.  Bound: at most :data:`MAX_MESSAGES` messages (beyond that
the markers overlap; ``wbt replay --out`` writes the numbers of any bag).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from msg_adapters.inputs import InvalidMessage, event_from_message
from msg_adapters.typed import stamped_event_from_message

from ..contract import EVENTS
from ..engine import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from ..figure_files import check_outputs, finish_figure, pyplot
from .replay import InputMessage, ReplayResult

#: Most messages one figure shows (about 0.02 in per message at the figure's width).
MAX_MESSAGES = 500
#: Characters of a rejection reason in the figure's list (the CSV has it in full); reasons listed.
SHOWN_REASON_CHARS, SHOWN_REASONS = 110, 12
#: Event lanes, bottom to top.
LANES = ("report", "scooter action", "intention", "other's action", "contributor")
_LANE_OF = {
    Contributor: "contributor",
    RobotAction: "other's action",
    RiderIntention: "intention",
    ScooterAction: "scooter action",
    RiderReport: "report",
}
#: (variable, mean column, sd column, colour)
BELIEF_SERIES = (
    ("w", "mean_w", "sd_w", "tab:blue"),
    ("t", "mean_t", "sd_t", "tab:orange"),
    ("wO", "mean_wO", "sd_wO", "tab:green"),
)
BELIEF_LABELS = {"w": "w: rider's well-being", "t": "t: rider's trust", "wO": "wO: other road\nuser's well-being"}
YIELD_COLOUR, UNYIELD_COLOUR = "tab:green", "tab:red"


def event_mark(item: InputMessage) -> tuple[str, str]:
    """(lane, mark) of one input message: mark is ``yield``/``unyield`` for actions and
    intentions, ``robot``/``scooter`` for contributors, ``w5.5 t6`` for a report (1..7 Likert), ``invalid`` for a
    message that does not decode to an event."""
    try:
        if item.relative_topic == EVENTS:
            event = stamped_event_from_message(item.message.value).event
        else:
            event = event_from_message(item.relative_topic, item.message.value)
    except InvalidMessage:
        return _lane_of_topic(item.relative_topic), "invalid"
    lane = _LANE_OF.get(type(event), "contributor")
    if isinstance(event, Contributor):
        return lane, event.who
    if isinstance(event, (RobotAction, ScooterAction)):
        return lane, ("unyield", "yield")[event.action]
    if isinstance(event, RiderIntention):
        return lane, ("unyield", "yield")[event.intention]
    if isinstance(event, RiderReport):
        shown = (f"{k}{v:g}" for k, v in (("w", event.wellbeing), ("t", event.trust)) if v is not None)
        return lane, " ".join(shown)
    return lane, type(event).__name__


def event_other(item: InputMessage) -> str:
    """The other road user a typed event names (``''``: the default one, as std_msgs inputs)."""
    if item.relative_topic != EVENTS:
        return ""
    try:
        return stamped_event_from_message(item.message.value).agent_id or ""
    except InvalidMessage:
        return ""


def _lane_of_topic(topic: str) -> str:
    tail = topic.rsplit("/", 1)[-1]
    return {
        "robot_action": "other's action",
        "rider_intention": "intention",
        "scooter_action": "scooter action",
        "rider_report": "report",
    }.get(tail, "contributor")


def trip_rows(result: ReplayResult) -> list[dict[str, Any]]:
    """What the figure plots, one dict per replay row (row 0 = the prior)."""
    if len(result.inputs) != len(result.rows) - 1:
        raise ValueError("the replay result does not carry its input messages (use replay_offline)")
    rows = []
    for n, row in enumerate(result.rows):
        lane, mark = ("", "") if n == 0 else event_mark(result.inputs[n - 1])
        other = "" if n == 0 else event_other(result.inputs[n - 1])
        shows_recommendation = n == 0 or row.recommendation_due
        rows.append(
            {
                "index": row.index,
                "time_s": row.time_s,
                "topic": row.topic,
                "lane": lane,
                "mark": mark,
                "status": row.status,
                "reason": row.reason,
                "other_road_user": other,
                **{key: getattr(row, key) for _, key, sd, _ in BELIEF_SERIES for key in (key, sd)},
                "p_intention_yield": row.p_intention_yield,
                "eu_unyield": row.eu_unyield,
                "eu_yield": row.eu_yield,
                "eu_gap": row.eu_yield - row.eu_unyield,
                "recommendation": row.recommendation if shows_recommendation else "",
            }
        )
    return rows


def plot_trip(result: ReplayResult, out: str | Path, force: bool = False) -> tuple[Path, Path]:
    """Draw the trip to ``out`` (a .png) and its numbers to the .csv beside it."""
    if len(result.rows) - 1 > MAX_MESSAGES:
        raise ValueError(
            f"{result.bag}: {len(result.rows) - 1} input messages; --plot draws at most {MAX_MESSAGES} "
            "(wbt replay --out writes the numbers of any bag)"
        )
    png, csv_path = check_outputs(out, force)
    rows = trip_rows(result)
    plt = pyplot()
    reasons = rejection_lines(rows)
    ratios = [3.0, 1.5, 1.6] + ([0.16 * len(reasons) + 0.1] if reasons else [])
    fig, axes = plt.subplots(
        len(ratios), 1, figsize=(11, 8.5 + 0.16 * len(reasons)), sharex=True, gridspec_kw={"height_ratios": ratios}
    )
    ax_b, ax_e, ax_r = axes[:3]
    x, width = time_axis(rows)
    _belief_panel(ax_b, x, rows)
    _event_panel(ax_e, x, rows)
    _recommendation_panel(ax_r, x, rows, width)
    if reasons:
        ax_r.tick_params(labelbottom=True)  # the shared x axis's labels, above the list
        axes[3].axis("off")
        axes[3].text(0.0, 1.0, "\n".join(reasons), transform=axes[3].transAxes, va="top", fontsize=7.5)
    ax_r.set_xlabel("time since the first input message (s; the prior just before 0)")
    ax_r.set_xlim(min(x) - width, max(x) + width)
    fig.suptitle(
        f"{Path(result.bag).name}: objective {result.objective}, C = {result.yield_cost:g}, "
        f"model {result.model_fingerprint[:12]}",
        fontsize=12,
    )
    return finish_figure(fig, png, csv_path, rows)


def rejection_lines(rows: list[dict]) -> list[str]:
    """``#n at T s: reason`` for each rejected message (as numbered beside its cross), bounded."""
    rejected = [r for r in rows[1:] if r["status"] == "rejected"]
    lines = []
    for n, r in enumerate(rejected[:SHOWN_REASONS], 1):
        reason = (
            r["reason"] if len(r["reason"]) <= SHOWN_REASON_CHARS else r["reason"][: SHOWN_REASON_CHARS - 3] + "..."
        )
        lines.append(f"#{n} at {r['time_s']:g} s, {r['topic']}: rejected, {reason}")
    if len(rejected) > SHOWN_REASONS:
        lines.append(f"... and {len(rejected) - SHOWN_REASONS} more rejected (every reason is in the CSV)")
    return lines


def time_axis(rows: list[dict]) -> tuple[list[float], float]:
    """(x of each row in seconds, a bar width): messages at their log time since the first
    input; the prior one bar width before 0; the width 0.6 of the closest two distinct times, at
    least 0.8 % of the trip's span."""
    times = sorted({r["time_s"] for r in rows[1:]})
    gaps = [b - a for a, b in zip(times, times[1:]) if b - a > 0]
    span = times[-1] - times[0] if times else 0.0
    width = max(0.6 * min(gaps), 0.008 * span) if gaps else 0.6  # visible even for events 1 ms apart
    return [-width if n == 0 else float(r["time_s"]) for n, r in enumerate(rows)], width


def _belief_panel(ax: Any, x: list[float], rows: list[dict]) -> None:
    for name, mean_key, sd_key, colour in BELIEF_SERIES:
        mean = [r[mean_key] for r in rows]
        sd = [r[sd_key] for r in rows]
        ax.fill_between(
            x, [m - s for m, s in zip(mean, sd)], [m + s for m, s in zip(mean, sd)], color=colour, alpha=0.15, lw=0
        )
        ax.plot(x, mean, "-o", color=colour, ms=3.5, lw=1.6, label=BELIEF_LABELS[name])
    ax.set_ylim(0.0, 1.0)
    ax.set_ylabel("belief after the message\n(mean, band = +-1 sd)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8.5, frameon=False)


def _event_panel(ax: Any, xs: list[float], rows: list[dict]) -> None:
    for x, r in zip(xs[1:], rows[1:]):
        y = LANES.index(r["lane"]) if r["lane"] in LANES else 0
        mark = r["mark"]
        rejected = r["status"] == "rejected"
        if mark in ("yield", "unyield"):
            colour = YIELD_COLOUR if mark == "yield" else UNYIELD_COLOUR
            ax.plot(x, y, "^" if mark == "yield" else "v", color=colour, ms=9, mfc="none" if rejected else colour)
        else:
            ax.plot(x, y, "o", color="0.35", ms=6, mfc="none" if rejected else "0.35")
            label = {"robot": "R", "scooter": "S"}.get(mark, mark)
            ax.annotate(label, (x, y), xytext=(0, 7), textcoords="offset points", ha="center", fontsize=7)
        if r["other_road_user"]:
            ax.annotate(
                r["other_road_user"], (x, y), xytext=(0, -11), textcoords="offset points", ha="center", fontsize=6.5
            )
        if rejected:
            ax.plot(x, y, "x", color="black", ms=11, mew=1.5)
            number = sum(1 for q in rows[1 : r["index"] + 1] if q["status"] == "rejected")
            ax.annotate(f"#{number}", (x, y), xytext=(7, -9), textcoords="offset points", fontsize=7, weight="bold")
    ax.set_yticks(range(len(LANES)), LANES, fontsize=8.5)
    ax.set_ylim(-0.7, len(LANES) - 0.3)
    ax.grid(axis="x", alpha=0.3)
    handles = [
        ax.plot([], [], "^", color=YIELD_COLOUR, ms=8)[0],
        ax.plot([], [], "v", color=UNYIELD_COLOUR, ms=8)[0],
        ax.plot([], [], "o", color="0.35", ms=6)[0],
        ax.plot([], [], "x", color="black", ms=8)[0],
    ]
    labels = ["yield", "unyield", "contributor (R robot,\nS scooter), report", "rejected"]
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)


def _recommendation_panel(ax: Any, xs: list[float], rows: list[dict], width: float) -> None:
    shown = [(x, r) for x, r in zip(xs, rows) if r["recommendation"]]
    colours = [YIELD_COLOUR if r["recommendation"] == "yield" else UNYIELD_COLOUR for _, r in shown]
    ax.bar([x for x, _ in shown], [r["eu_gap"] for _, r in shown], width=width, color=colours)
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_ylabel("recommendation:\nEU(yield) - EU(unyield)")
    ax.grid(axis="y", alpha=0.3)
    from matplotlib.patches import Patch  # matplotlib is loaded by now (figure_files.pyplot)

    handles = [Patch(color=YIELD_COLOUR), Patch(color=UNYIELD_COLOUR)]
    ax.legend(
        handles,
        ["recommends yield", "recommends unyield"],
        loc="upper left",
        bbox_to_anchor=(1.0, 1.0),
        fontsize=8.5,
        frameon=False,
    )
