"""The robot of a simulated scene as an ``MjSpec``: the built-in Panda or an MJCF/URDF file, with its hand body."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco

from exocal.errors import ExocalError, InputFileError
from exocal.sim.panda_model import HAND_BODY, build_panda_spec


def robot_spec(robot_xml: str | None, hand_body: str | None) -> tuple[mujoco.MjSpec, Any, Any]:
    """(spec, hand body, joint filter) for the built-in Panda or an MJCF file."""
    if robot_xml is None:
        if hand_body not in (None, HAND_BODY):
            raise ExocalError(
                f"`hand_body` '{hand_body}' needs `robot_xml` (the built-in Panda's hand is '{HAND_BODY}')"
            )
        spec, _ = build_panda_spec()
        return spec, spec.body(HAND_BODY), lambda model, j: True
    if not hand_body:
        raise ExocalError(f"`robot_xml` {robot_xml} needs `hand_body` NAME (the body to mount the board on)")
    if not Path(robot_xml).is_file():
        raise InputFileError(robot_xml, "cannot load MJCF/URDF: file not found")
    try:
        spec = mujoco.MjSpec.from_file(str(robot_xml))
    except (ValueError, OSError) as exc:
        raise InputFileError(robot_xml, f"cannot load MJCF: {str(exc).splitlines()[0]}") from exc
    spec.compiler.fusestatic = False  # URDF: keep links joined by fixed joints (the hand) as bodies
    spec.compiler.discardvisual = False  # URDF defaults to discarding non-colliding geoms: the board is one
    hand = spec.body(hand_body)
    if hand is None:
        names = [b.name for b in spec.bodies if b.name]
        raise InputFileError(robot_xml, f"no body '{hand_body}'; bodies: {', '.join(names)}")

    def above_hand(model: Any, j: int) -> bool:
        """Hinge joints on the chain from the world to the hand (skips finger joints)."""
        hand_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, hand_body)
        b = hand_id
        chain = set()
        while b > 0:
            chain.add(b)
            b = model.body_parentid[b]
        return int(model.jnt_bodyid[j]) in chain

    return spec, hand, above_hand
