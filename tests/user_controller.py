"""A user's controller file as the tests write it to disk — an installed plugin, a
``--components`` file, code a sweep worker must load: a constant torque on every axis."""

_CONTROLLER = '''
from typing import Literal

import numba as nb

from workbench.components import CONTROLLERS, STEP_SIGNATURE, Fields, Model, Output, Section, Spec


class Cfg(Section):
    type: Literal["{name}"] = "{name}"
    torque_nm: float = {torque!r}


SPEC = Spec(params=Fields(torque=1), outputs=(Output("torque", signal="tau_cmd"),))
I, P = SPEC.I, SPEC.P


@nb.njit(STEP_SIGNATURE, cache=False)
def step(f, i, s, bus, k):
    for a in range(3):
        bus[i[I.torque] + a] = f[P.torque]


def build(cfg, ctx):
    return Model(params={{"torque": cfg.torque_nm}})
'''

_REGISTER = '''

CONTROLLERS.register("{name}", Cfg, SPEC, step, "a user's test controller")(build)
'''


def controller_source(name: str, *, torque_nm: float = 0.0, register: bool = True,
                      marker=None) -> str:
    """The file's text: the controller of type ``name`` (registering itself unless
    ``register=False``); with ``marker``, importing it writes that file (so a test sees whether
    it was ever imported)."""
    text = _CONTROLLER.format(name=name, torque=float(torque_nm))
    if register:
        text += _REGISTER.format(name=name)
    if marker is not None:
        text = f"open({str(marker)!r}, 'w').write('imported')\n" + text
    return text
