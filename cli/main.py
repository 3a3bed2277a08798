"""``rodpump`` console script.

Errors a user can make (a bad well file, an unknown condition) end with exit status 2 and one
line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


from rodpump import plots
from rodpump.conditions import CONDITION_IDS, condition
from rodpump.solver import card_record, simulate_conditions
from rodpump.wells import WellError, well_from_dict

EXIT_USAGE = 2
EXAMPLE_WELLS = Path(__file__).resolve().parent.parent / "examples" / "wells"
CALIBRATION_PER_CONDITION = 6  # cards per condition per calibration well of the fleet model


class UsageError(Exception):
    """A mistake in what the user asked for; reported as one line, exit status 2."""


def _whole_number(low: int, high: int | None = None):
    """An argparse type: a whole number from ``low`` to ``high`` (None: no top)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if high is None and value < low:
            raise argparse.ArgumentTypeError(f"must be {low} or more, not {value}")
        if high is not None and not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must lie in {low}..{high}, not {value}")
        return value

    return parse


_seed = _whole_number(0)  # numpy's generators take no seed below 0
_port = _whole_number(1, 65535)  # the operating system would take 99999 as 34463


def settings():
    """The service's settings from the environment (and .env), or the settings that are wrong, as
    one line: the variables are the fields' names in capitals."""
    from pydantic import ValidationError

    from service.settings import get_settings

    try:
        return get_settings()
    except ValidationError as exc:
        wrong = "; ".join(f"{'.'.join(map(str, e['loc'])).upper() or 'settings'}: {e['msg']}" for e in exc.errors())
        raise UsageError(f"bad settings: {wrong}") from None


def load_well(path: str):
    """Read and validate a well JSON file."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise UsageError(f"cannot read well file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise UsageError(f"{path}: not a text file (not UTF-8)") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    try:
        return well_from_dict(data)
    except WellError as exc:
        raise UsageError(f"{path}: {exc}") from None


def _write(path: str, payload: bytes | str) -> None:
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(payload, bytes):
            target.write_bytes(payload)
        else:
            target.write_text(payload)
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror}") from None


def card_csv(result, i: int = 0) -> str:
    """One simulated card as CSV: time, polished-rod position and load, pump position and load."""
    rows = ["time_s,position_m,load_n,pump_position_m,pump_load_n"]
    for t, x, f, xp, fp in zip(result.time[i], result.position[i], result.load[i], result.pump_position[i], result.pump_load[i]):
        rows.append(f"{t:.4f},{x:.5f},{f:.1f},{xp:.5f},{fp:.1f}")
    return "\n".join(rows) + "\n"


def cmd_simulate(args: argparse.Namespace) -> int:
    well = load_well(args.well)
    if not 0.0 <= args.severity <= 1.0:
        raise UsageError("--severity: must lie in [0, 1]")
    if not 20 <= args.points <= 5000:
        raise UsageError("--points: must lie in [20, 5000]")
    if args.gallery:
        from .progress import ProgressBar

        bar = ProgressBar("gallery")
        result = simulate_conditions(well, CONDITION_IDS, args.severity, seed=args.seed, points=args.points,
                                     on_stroke=lambda done, most: bar("simulating", done / most))
        bar("done", 1.0)
        names = [condition(c).name for c in CONDITION_IDS]
        _write(args.gallery, plots.gallery_png(
            names, result.position, result.load, result.static_load_max, result.static_load_min,
            suptitle=f"{well.name}: simulated surface cards, severity {args.severity:g}",
        ))
        print(f"gallery of {len(names)} conditions written to {args.gallery}")
        return 0
    if not args.condition:
        raise UsageError("--condition or --gallery is required")
    try:
        condition(args.condition)
    except KeyError as exc:
        raise UsageError(str(exc.args[0])) from None
    result = simulate_conditions(well, [args.condition], args.severity, seed=args.seed, points=args.points)
    if args.out:
        _write(args.out, card_csv(result))
    if args.plot:
        _write(args.plot, plots.card_png(
            result.position[0], result.load[0], result.static_load_max[0], result.static_load_min[0],
            title=f"{well.name}: {condition(args.condition).name}, severity {args.severity:g}",
        ))
    if args.json:
        print(json.dumps(card_record(result, 0, args.condition)))
    elif not (args.out or args.plot):
        summary = card_record(result, 0, args.condition)
        print(f"{args.condition}: PPRL {summary['polished_rod_load_max_n'] / 1e3:.2f} kN, "
              f"MPRL {summary['polished_rod_load_min_n'] / 1e3:.2f} kN, "
              f"plunger stroke {summary['plunger_stroke_m']:.3f} m, Q {summary['liquid_rate_m3_per_day']:.2f} m3/d")
    return 0


def cmd_serve(args: argparse.Namespace) -> int:
    from .serve import serve

    config = settings()
    workers = config.workers if args.workers is None else args.workers
    if workers < 0:
        raise UsageError("--workers: must be 0 or more")
    return serve(args.host or config.host, args.port or config.port, workers, config)


def cmd_api(args: argparse.Namespace) -> int:
    from .serve import api_command

    config = settings()
    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers: must be 1 or more")
    command = api_command(args.host or config.host, args.port or config.port, config, args.workers,
                          args.timeout_graceful_shutdown)
    sys.stdout.flush()
    os.execv(command[0], command)  # this process becomes uvicorn: one pid for a supervisor to signal
    return 0  # not reached


def cmd_train_fleet(args: argparse.Namespace) -> int:
    from modelstore import FLEET, FLEET_LOADS, ModelStore
    from rodpump.conditions import FIELD_PREVALENCE, FLEET_FAULT_RANGES
    from rodpump.dataset import FLEET_CALIBRATION_MEASUREMENT_ERROR, fleet_card_set, wells_card_set
    from worker.training import train_and_store

    from .progress import ProgressBar

    if args.wells < 2 or args.per_condition < 1:
        raise UsageError("--wells must be at least 2 and --per-condition at least 1")
    bar = ProgressBar("train-fleet")
    training = fleet_card_set(args.wells, args.per_condition, args.seed,
                              on_progress=lambda f: bar("simulating", 0.4 * f))
    validation = fleet_card_set(max(2, args.wells // 3), max(1, args.per_condition // 2), args.seed + 7919, 1.5,
                                on_progress=lambda f: bar("simulating", 0.4 + 0.1 * f))
    # the temperature is fitted on wells the fleet's population does not hold (the example
    # wells: the seed's, RP 11L's, a fibreglass string, a deviated well, a field well's
    # registration), their cards as rough as the field's: the fleet model diagnoses wells and
    # controllers it was not trained on
    calibration_wells = sorted(Path(args.calibration_wells).glob("*.json")) if args.calibration_wells else []
    shifted = wells_card_set([load_well(p) for p in calibration_wells], CALIBRATION_PER_CONDITION,
                             args.seed + 104729, error=FLEET_CALIBRATION_MEASUREMENT_ERROR,
                             on_progress=lambda f: bar("simulating", 0.5 + 0.1 * f)) \
        if calibration_wells else None
    store = ModelStore(args.out or settings().fleet_model_dir)
    # the fleet model of cards that come alone (shape), and the one of cards that come with their
    # rod string and pump (FLEET_LOADS), from the same simulated cards
    models = {"shape": (FLEET, ("shape", "fd")), "loads": (FLEET_LOADS, ("shape_loads",))}
    chosen = list(models) if args.model == "both" else [args.model]
    for i, kind in enumerate(chosen):
        name, feature_sets = models[kind]
        result = train_and_store(
            None, store, name, feature_sets=feature_sets, seed=args.seed, card_sets=(training, validation),
            shifted_set=shifted,
            progress=lambda stage, f, i=i: bar(stage, 0.6 + 0.4 * (i + f) / len(chosen)),
            extra_meta={"fleet": {"wells": args.wells, "per_condition": args.per_condition, "seed": args.seed,
                                  "calibration_wells": [p.stem for p in calibration_wells],
                                  "calibration_per_condition": CALIBRATION_PER_CONDITION if calibration_wells else 0,
                                  "fault_ranges": FLEET_FAULT_RANGES},
                        "condition_prior": FIELD_PREVALENCE},
        )
        print(f"fleet model {name}/{result['version']}: {result['classifier']} on {result['feature_set']}, "
              f"validation accuracy {result['validation_accuracy']:.3f}, calibration temperature "
              f"{result['temperature']:.3f}, out-of-distribution threshold {result['ood_threshold']:.2f}, "
              f"in {store.root / name / result['version']}")
    return 0


def cmd_worker(args: argparse.Namespace) -> int:
    from redis import Redis
    from redis.exceptions import ConnectionError as RedisConnectionError

    from worker.main import QUEUES, run_worker

    config = settings()
    if not config.redis_url:
        raise UsageError("REDIS_URL is not set")
    queues = [q.strip() for q in args.queues.split(",") if q.strip()]
    unknown = sorted(set(queues) - set(QUEUES))
    if unknown or not queues:
        raise UsageError(f"--queues: unknown queue(s) {', '.join(unknown) or '(none)'}; known: {', '.join(QUEUES)}")
    try:
        Redis.from_url(config.redis_url).ping()  # a wrong or unreachable REDIS_URL said once, plainly
    except ValueError as exc:
        raise UsageError(f"REDIS_URL: {exc}") from None
    except RedisConnectionError as exc:
        raise UsageError(f"REDIS_URL: cannot reach Redis ({exc})") from None
    run_worker(config.redis_url, queues, config.job_monitoring_interval_s, burst=args.burst)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rodpump", description="Sucker-rod pump simulation and diagnosis.")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="simulate a dynamometer card, or a gallery of all 16 conditions")
    sim.add_argument("--well", required=True, help="well JSON file (keys carry units, e.g. stroke_length_m)")
    sim.add_argument("--condition", help=f"one of: {', '.join(CONDITION_IDS)}")
    sim.add_argument("--severity", type=float, default=0.5, help="0 mild .. 1 severe (default 0.5)")
    sim.add_argument("--seed", type=_seed, default=0, help="random seed (sand impulses)")
    sim.add_argument("--points", type=int, default=200, help="samples per card (default 200)")
    sim.add_argument("--out", help="write the card as CSV")
    sim.add_argument("--plot", help="write a PNG of the card with the static load lines")
    sim.add_argument("--json", action="store_true", help="print one JSON object with the card and its numbers")
    sim.add_argument("--gallery", help="write a PNG of all 16 conditions for the well")
    sim.set_defaults(handler=cmd_simulate)

    srv = sub.add_parser("serve", help="run the whole stack: Redis (unless REDIS_URL), workers, API")
    srv.add_argument("--host", default=None, help="API address (default: HOST or 127.0.0.1)")
    srv.add_argument("--port", type=_port, default=None, help="API port (default: PORT or 8000)")
    srv.add_argument("--workers", type=int, default=None, help="RQ worker processes (default: WORKERS or 2)")
    srv.set_defaults(handler=cmd_serve)

    api = sub.add_parser("api", help="run the API alone (uvicorn, with the settings' bounds on slow clients)")
    api.add_argument("--host", default=None, help="address (default: HOST or 127.0.0.1)")
    api.add_argument("--port", type=_port, default=None, help="port (default: PORT or 8000)")
    api.add_argument("--workers", type=int, default=None, help="API processes (uvicorn's --workers; default one)")
    api.add_argument("--timeout-graceful-shutdown", type=int, default=None,
                     help="seconds requests in progress get at a stop (default: as long as they take)")
    api.set_defaults(handler=cmd_api)

    fleet = sub.add_parser("train-fleet", help="rebuild the fleet model (shape features, many random wells)")
    fleet.add_argument("--seed", type=_seed, default=0)
    fleet.add_argument("--wells", type=int, default=64, help="random wells in the training set")
    fleet.add_argument("--per-condition", type=int, default=4, help="cards per condition per well")
    fleet.add_argument("--out", default=None, help="model store (default: the shipped models/ directory)")
    fleet.add_argument("--model", choices=("both", "shape", "loads"), default="both",
                       help="the fleet model of cards alone (shape), of cards with their rod string and pump "
                       "(loads), or both")
    fleet.add_argument("--calibration-wells", default=str(EXAMPLE_WELLS),
                       help="directory of well JSON files whose simulated cards the probabilities are calibrated on "
                       "(default: examples/wells; empty: the validation set)")
    fleet.set_defaults(handler=cmd_train_fleet)

    wrk = sub.add_parser("worker", help="run one RQ worker (REDIS_URL must be set)")
    wrk.add_argument("--queues", default="train,invert,simulate", help="comma-separated queue names")
    wrk.add_argument("--burst", action="store_true", help="exit when the queues are empty")
    wrk.set_defaults(handler=cmd_worker)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except UsageError as exc:
        print(f"rodpump: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
