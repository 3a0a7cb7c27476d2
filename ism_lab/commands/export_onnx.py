"""`ism-lab export-onnx --run runs/NAME`: the run's policy as ONNX (runs/NAME/policy.onnx)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "export-onnx",
        help="write a trained policy as an ONNX model",
        description="Write a run's policy as an ONNX model (input 'obs', outputs 'logits' and "
        "'actions'), e.g. for Unity's inference engine. The policy alone: MAPPO's "
        "critic stays out; a CommNet takes a team at once (inputs 'obs' and 'links').",
    )
    p.add_argument(
        "--run", required=True, metavar="DIR", help="the run folder to export: any path, or a bare name under runs/"
    )
    p.add_argument("--out", metavar="FILE", help="output file (default: DIR/policy.onnx)")
    p.set_defaults(func=run_export)


def run_export(args) -> int:
    from pathlib import Path

    from ism_lab.rl.evaluate import load_run
    from ism_lab.rl.export import export_onnx
    from ism_lab.rl.runs import RunDir

    cfg, net, record = load_run(args.run)
    out = Path(args.out) if args.out else RunDir.from_cli(args.run).onnx_path
    meta = {
        "mode": cfg.mode,
        "layout": cfg.layout,
        "steps": record.get("steps", ""),
        "outputs": "logits: per-branch logits, concatenated; actions: argmax of each branch",
    }
    export_onnx(net, out, meta)
    if net.team:
        print(
            f"wrote {out} (inputs 'obs' [teams, robots, {net.obs_dim}] float32 and 'links' [teams, robots, robots] "
            f"float32, 1 where robot j's message reaches robot i; outputs 'logits' [teams, robots, "
            f"{sum(net.nvec)}], 'actions' [teams, robots, {len(net.nvec)}] int64)"
        )
    else:
        print(
            f"wrote {out} (input 'obs' [batch, {net.actor_dim}] float32; outputs 'logits' "
            f"[batch, {sum(net.nvec)}], 'actions' [batch, {len(net.nvec)}] int64)"
            + (
                ": the policy alone, on the local observation (the critic's ISM-Global stays out)"
                if net.actor_dim != net.obs_dim
                else ""
            )
        )
    return 0
