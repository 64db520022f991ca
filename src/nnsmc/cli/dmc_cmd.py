"""``nnsmc dmc``: one episode of dm_control's cartpole balance with an nnsmc controller.

The suite's own model (1 kg cart, distributed 0.1 kg pole of 1 m, control
±1 with gear 10, 1000 steps of 10 ms) is identified from its physics; the
controller is built on the identified nominal parameters with yd = 0 and the
actuator's force limit, reads qpos/qvel each control step and its force is
sent as the action u/gear, clipped to [-1, 1].  Prints the episode return
(``--json``: one JSON object with ``return``, ``seed``, ``controller``, ...).
"""

from __future__ import annotations

import argparse

from ..config import parse_sets
from ..dmc import DOMAINS
from ..outputs import dumps
from .common import bounded_int


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dmc", help="run a controller on dm_control's cartpole balance task", description=__doc__)
    p.add_argument("--domain", default="cartpole", choices=sorted(DOMAINS), help="dm_control domain (default cartpole)")
    p.add_argument("--task", default="balance", help="dm_control task (default balance)")
    p.add_argument("--controller", required=True, help="controller name, e.g. lqr, stsmc, smc-sat, iansmc")
    p.add_argument("--seed", type=bounded_int(0, 2**32 - 1), default=0, help="task seed, task_kwargs={'random': N} (default 0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a controller or nominal-plant parameter (applied after the identified ones)")
    p.add_argument("--json", action="store_true", help="print one JSON object (keys return, seed, controller, ...)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ..dmc import episode  # imports mujoco and dm_control: only when the command runs

    ep = episode(args.controller, args.seed, parse_sets(args.set), domain=args.domain, task=args.task)
    if args.json:
        print(dumps(ep.as_json()))
        return 0
    print(f"{args.domain}/{args.task} seed {args.seed} {args.controller}: return {ep.episode_return:.2f} "
          f"over {ep.steps} steps")
    ident = ep.identification
    p = ident.params
    print(f"  identified: M = {p.M:.4g} kg, m = {p.m:.4g} kg, l = {p.lc:.4g} m, J = {p.J:.4g} kg m^2, "
          f"hinge sign {ident.hinge_sign:+d}, force limit {ident.u_max} N (gear {ident.gear:g})")
    print(f"  saturated {100 * ep.saturated_fraction:.1f} % of steps, max |theta| {ep.theta_max:.3g} rad, "
          f"max |y| {ep.y_abs_max:.3g} m, rms action {ep.action_rms:.3g}")
    return 0
