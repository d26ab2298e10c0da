"""Where the time of one contact evaluation goes, on the states a scenario really visits.

Run: ``.venv/bin/python benchmarks/contact_split.py [--scenario NAME] [--sim-time S]`` (prints
figures; no assertions). The scenario runs ``--sim-time`` seconds with the exact detection while
the body states of every contact evaluation (the solver's stages) are recorded; every
``--every``-th of them is then replayed in compiled loops (no Python call per evaluation), best
of ``--repeats``:

* the rig's load kernel (``rollerrig.rig_model.exudyn_rig.kernel.rig_evaluate``: the four pairs,
  their wrenches and the body loads) without the contact, with the exact detection and with the
  geometry tables, in us per evaluation;
* the exact detection of one pair in stages, each the previous one plus a step of
  ``rollerrig.rig_model.contact.kernels.detection.detect_into``: the gap window, the normal lines
  on it, the roller values (``F`` on the grid), the candidate loops, the refinement and acceptance
  of the candidates; then the whole ``detect_into`` and the tabulated detection, in us per pair.

The stages call the detection's private steps: this script probes the kernels' inside and
changes with them.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit
from quick import add_quick_flag, apply_quick

from rollerrig.rig_model.contact.kernels import detection, tabulated
from rollerrig.rig_model.contact.rig_pairs import PAIRS
from rollerrig.rig_model.exudyn_rig import kernel as rig_kernel
from rollerrig.scenario import load_scenario
from rollerrig.simulation import HilSimulation

STAGES = ("gap window", "+ normal lines", "+ roller values", "+ candidates", "+ refinement, acceptance")


def _model(scenario: str, geometry: str):  # noqa: ANN202 (the rig model of a HilSimulation)
    return HilSimulation(load_scenario(scenario, [f'model.contact_geometry="{geometry}"'])).model


def _kernel_args(model, q: np.ndarray, v: np.ndarray, contact: bool) -> tuple:  # noqa: ANN001
    """The arguments of ``rig_evaluate`` for the state ``(q, v)``, the model's own buffers."""
    return q, v, contact, model._buffers


def record_states(scenario: str, sim_time: float) -> tuple[np.ndarray, np.ndarray]:
    """``(q, v)`` of every contact evaluation of ``sim_time`` s of ``scenario`` (exact detection)."""
    sim = HilSimulation(load_scenario(scenario, ['model.contact_geometry="exact"']))
    model = sim.model
    kernel = model._kernel
    states: list[tuple[np.ndarray, np.ndarray]] = []

    def recording(q: np.ndarray, v: np.ndarray, *rest: object) -> int:
        if rest[0]:  # compute_contact
            states.append((q.copy(), v.copy()))
        return kernel(q, v, *rest)

    model._kernel = recording
    sim.advance(sim_time)
    return np.array([q for q, _ in states]), np.array([v for _, v in states])


@njit
def _evaluate_all(q, v, compute, buffers) -> None:  # noqa: ANN001
    for j in range(q.shape[0]):
        rig_kernel.rig_evaluate(q[j], v[j], compute, buffers)


def _best(fn, repeats: int) -> float:  # noqa: ANN001
    fn()
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def evaluation_figures(scenario: str, q: np.ndarray, v: np.ndarray, repeats: int) -> dict[str, float]:
    """us per evaluation of the load kernel: without contact, exact, tabulated."""
    out = {}
    for geometry in ("exact", "tabulated"):
        model = _model(scenario, geometry)
        for contact in (False, True):
            if geometry == "tabulated" and not contact:
                continue
            args = _kernel_args(model, q, v, contact)
            label = geometry if contact else "no contact"
            out[label] = 1e6 * _best(lambda a=args: _evaluate_all(*a), repeats) / q.shape[0]
    return out


def pair_poses(model, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: ANN001
    """Wheel frame ``R``, origin ``O`` and side index of every pair of every state (as ``rig_pairs``)."""
    half_spacing = model.contact.kernel_args[6][0]
    band = model.contact.kernel_args[5]
    rotations, origins, sides = [], [], []
    for j in range(q.shape[0]):
        rig_kernel.rig_evaluate(*_kernel_args(model, q[j], v[j], False))
        for k, (i, side) in enumerate(PAIRS):
            frame = np.empty((3, 3))
            detection.wheel_frame(model._rotation[i], frame)
            centre = model._state[i, rig_kernel.STATE_POSITION : rig_kernel.STATE_POSITION + 3]
            rotations.append(frame)
            origins.append(centre + model._rotation[i][:, 1] * side * half_spacing - band[k])
            sides.append(0 if side == 1 else 1)
    return np.array(rotations), np.array(origins), np.array(sides)


@njit
def _detect_stage(stage, rotations, origins, sides, wheels, rollers, grids, pieces, bounds, max_pen,
                  works, tables) -> float:  # fmt: skip
    """Stage ``stage`` (index in STAGES; 5: ``detect_into``, 6: tabulated) for every pose."""
    total = 0.0
    for j in range(rotations.shape[0]):
        s = sides[j]
        wheel, roller, grid, work = wheels[s], rollers[s], grids[s], works[s]
        piece_data, bound = pieces[s], bounds[s]
        if stage == 5:
            total += detection.detect_into(
                rotations[j], origins[j], wheel, roller, grid, piece_data, bound, max_pen, work
            )[1]
            continue
        if stage == 6:
            total += tabulated.detect_tabulated(
                rotations[j], origins[j], wheel, roller, grid, piece_data, bound, max_pen, work, tables[s]
            )[1]
            continue
        slope, y_axis, f, inside, key, g, cand, found, pose, _, _ = work
        detection._pose_into(rotations[j], origins[j], pose)
        k_lo, k_hi = detection._gap_window(pose, grid, bound, max_pen)
        total += k_hi
        if stage == 0 or k_hi <= k_lo:
            continue
        span = detection._grid_lines(pose, grid, slope, y_axis, k_lo, k_hi)
        if stage == 1:
            continue
        o = 1
        for _ in range(int(piece_data[0])):
            curved, keys, ys, gtab, start, o = detection._piece(piece_data, o)
            detection._piece_values(slope, y_axis, curved, keys, gtab, start, f, inside, key, g, span)
            if stage == 3:  # the candidate loops of _piece_contacts alone
                total += detection._sign_changes(f, inside, span, cand)
                total += detection._near_tangencies(f, inside, span, cand)
            elif stage == 4:
                total += detection._piece_contacts(
                    wheel, roller, grid, curved, keys, ys, start, f, inside, key, pose, max_pen, cand, found,
                    0, span,
                )  # fmt: skip
        total += f[1, k_lo]
    return total


def pair_figures(scenario: str, q: np.ndarray, v: np.ndarray, repeats: int) -> tuple[list[float], float]:
    """us per pair of each stage, ``detect_into`` and the tabulated detection; mean window points."""
    model = _model(scenario, "tabulated")
    rotations, origins, sides = pair_poses(model, q, v)
    wheels, rollers, grids, pieces, bounds, _, params = model.contact.kernel_args[:7]
    works, tables = model.contact.kernel_args[9], model.contact.kernel_args[10]
    data = (rotations, origins, sides, wheels, rollers, grids, pieces, bounds, params[8], works, tables)
    figures = [
        1e6 * _best(lambda st=stage: _detect_stage(st, *data), repeats) / rotations.shape[0]
        for stage in range(len(STAGES) + 2)
    ]
    points = [
        np.subtract(*reversed(detection._gap_window(detection._pose(r, o), grids[s], bounds[s], params[8])))
        for r, o, s in zip(rotations, origins, sides, strict=True)
    ]
    return figures, float(np.mean(points))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenario2_imbalance_filter")
    parser.add_argument("--sim-time", type=float, default=0.5, help="simulated seconds recorded [s]")
    parser.add_argument("--every", type=int, default=4, help="replay every n-th recorded state")
    parser.add_argument("--repeats", type=int, default=5)
    add_quick_flag(parser)
    args = apply_quick(parser.parse_args(), sim_time=0.02, repeats=1)
    q, v = record_states(args.scenario, args.sim_time)
    q, v = q[:: args.every], v[:: args.every]
    print(f"{args.scenario}: {q.shape[0]} recorded states replayed (of {args.sim_time} s simulated)")
    print("load kernel, us per evaluation (four pairs, wrenches, body loads):")
    for label, us in evaluation_figures(args.scenario, q, v, args.repeats).items():
        print(f"  {label:28s} {us:7.2f}")
    figures, points = pair_figures(args.scenario, q, v, args.repeats)
    print(f"exact detection of one pair, us (cumulative; the gap window holds {points:.1f} grid points):")
    for label, us in zip((*STAGES, "detect_into (whole)", "tabulated detection"), figures, strict=True):
        print(f"  {label:28s} {us:7.2f}")


if __name__ == "__main__":
    main()
