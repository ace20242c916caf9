"""What MuJoCo reports during a flight, recorded by the simulation: its warnings (a callback that
never raises, and the one line that names them) and each new contact of a vehicle's geom.
"""

from __future__ import annotations

import mujoco

__all__ = ["WarningSink", "warning_text", "record_new_contacts"]


class WarningSink:
    """Collects MuJoCo warning messages (the callback must never raise: that aborts the process)."""

    def __init__(self) -> None:
        self.messages: list[str] = []

    def __call__(self, msg: str) -> None:
        self.messages.append(str(msg).strip())


def warning_text(d: mujoco.MjData, sink: WarningSink) -> str:
    """One line naming the MuJoCo warnings raised in ``d``, with the last message of ``sink``."""
    nums = d.warning.number
    kinds = [name for name, w in mujoco.mjtWarning.__members__.items() if w.value < len(nums) and nums[w.value] > 0]
    detail = sink.messages[-1] if sink.messages else ""
    return f"MuJoCo warning {', '.join(kinds)}" + (f" ({detail})" if detail else "")


def record_new_contacts(model: mujoco.MjModel, d: mujoco.MjData, geom_vehicle, *, active_pairs: set, out: list) -> None:
    """Append (t [s], vehicle index, other geom's name) to ``out`` for each contact of a vehicle's
    geom (``geom_vehicle[g]`` ≥ 0) that was not in contact at the last step (``active_pairs``, the
    geom pairs then, updated to now).
    """
    now = set()
    for c in range(d.ncon):
        con = d.contact[c]
        g1, g2 = int(con.geom1), int(con.geom2)
        if geom_vehicle[g1] < 0 and geom_vehicle[g2] < 0:
            continue
        key = (g1, g2) if g1 < g2 else (g2, g1)
        now.add(key)
        if key not in active_pairs:
            for g, other in ((g1, g2), (g2, g1)):
                v = geom_vehicle[g]
                if v >= 0:
                    oname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, other) or f"geom{other}"
                    out.append((float(d.time), v, oname))
    active_pairs.clear()
    active_pairs.update(now)
