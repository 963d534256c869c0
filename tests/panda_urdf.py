"""Write tests/data/panda.urdf from exocal's Panda DH table (run: PYTHONPATH=. python tests/panda_urdf.py).

Joint i's origin is the modified-DH fixed part ``RotX(alpha) TransX(a) TransZ(d)`` (xyz
``(a, -d sin alpha, d cos alpha)``, rpy ``(alpha, 0, 0)``) and it turns about its own z; the
``panda_hand`` link sits 0.107 m along link 7's z turned -45 deg about it. So its FK is
``exocal.geometry.kinematics.panda()`` exactly. Visuals are primitive cylinders and spheres.
"""

from __future__ import annotations

import math
from pathlib import Path

from exocal.geometry import kinematics

HERE = Path(__file__).resolve().parent / "data"


def _link(name: str, geoms: str) -> str:
    return (
        f'  <link name="{name}">\n'
        '    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.0"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>\n'
        f"{geoms}"
        "  </link>\n"
    )


def _cylinder(radius: float, length: float, xyz: str = "0 0 0", rpy: str = "0 0 0") -> str:
    body = f'<origin xyz="{xyz}" rpy="{rpy}"/><geometry><cylinder radius="{radius}" length="{length}"/></geometry>'
    return f"    <visual>{body}</visual>\n    <collision>{body}</collision>\n"


def panda_urdf() -> str:
    """The URDF text (floats written with repr, so they round-trip exactly)."""
    parts = ['<?xml version="1.0"?>\n<robot name="panda_dh">\n', _link("panda_link0", _cylinder(0.07, 0.1, "0 0 0.05"))]
    for i, (a, d, alpha) in enumerate(kinematics.PANDA_DH, start=1):
        lo, hi = kinematics.PANDA_LIMITS_RAD[i - 1]
        parts.append(_link(f"panda_link{i}", _cylinder(0.06, 0.12)))
        xyz = f"{a!r} {-d * math.sin(alpha)!r} {d * math.cos(alpha)!r}"
        parts.append(
            f'  <joint name="panda_joint{i}" type="revolute">\n'
            f'    <parent link="panda_link{i - 1}"/><child link="panda_link{i}"/>\n'
            f'    <origin xyz="{xyz}" rpy="{alpha!r} 0 0"/><axis xyz="0 0 1"/>\n'
            f'    <limit lower="{lo!r}" upper="{hi!r}" effort="87" velocity="2.175"/>\n'
            "  </joint>\n"
        )
    parts.append(_link("panda_hand", _cylinder(0.04, 0.1, "0 0 0.02", f"{math.pi / 2!r} 0 0")))
    parts.append(
        '  <joint name="panda_hand_joint" type="fixed">\n'
        '    <parent link="panda_link7"/><child link="panda_hand"/>\n'
        f'    <origin xyz="0 0 {kinematics.PANDA_FLANGE_M!r}" rpy="0 0 {kinematics.PANDA_HAND_YAW_RAD!r}"/>\n'
        "  </joint>\n"
    )
    parts.append("</robot>\n")
    return "".join(parts)


if __name__ == "__main__":
    (HERE / "panda.urdf").write_text(panda_urdf())
