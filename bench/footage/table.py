"""The README's real-footage table from bench/results/footage.json (no hand-typed figure):
`python3 -m bench.footage.table [--write README.md]` (between the footage-table markers)."""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "..", "results", "footage.json")
METHODS = ("interp", "detector", "trivial_fusion", "tracker", "fused", "nokey_fused")
BEGIN, END = "<!-- footage-table:begin -->", "<!-- footage-table:end -->"


def table(path=RESULTS):
    with open(path) as f:
        data = json.load(f)
    rows = ["| clip | fps | keyframes | " + " | ".join(f"{m} median / mean / p90 px (n, missing)" for m in METHODS)
            + " | fused % height | unsolved (tracker / fused / no-key) | fps detector / tracker / fused"
            " (fused cost) | no-key foot plants, largest slide cm |",
            "|---|---|---|" + "---|" * len(METHODS) + "---|---|---|---|"]
    for c in data["clips"]:
        cells = []
        for m in METHODS:
            if c.get(f"{m}_px_median") is None:
                cells.append("—")
                continue
            cells.append(f"{c[f'{m}_px_median']:.2f} / {c[f'{m}_px_mean']:.2f} / {c[f'{m}_px_p90']:.2f} "
                         f"({c.get(f'{m}_n', '?')}, {c.get(f'{m}_missing', 0)})")
        un = c.get("unsolved_frames", {})
        fps = " / ".join("—" if c.get(k) is None else f"{c[k]:.1f}" for k in ("detector_fps", "tracker_fps", "fused_fps"))
        if c.get("fused_cost_ratio") is not None:
            fps += f" ({c['fused_cost_ratio']:.2f}x)"
        slide = c.get("nokey_foot_slide_max_m")
        feet = f"{len(c.get('nokey_foot_plants') or [])}, " + ("—" if slide is None else f"{slide * 100:.1f}")
        rows.append(f"| {c['name']} | {c['fps']:.0f} | {', '.join(map(str, c['keyframes']))} | " + " | ".join(cells)
                    + f" | {c.get('fused_pct_height_median', float('nan')):.1f} | "
                    f"{len(un.get('tracker', []))} / {len(un.get('fused', []))} / {len(un.get('nokey_fused', []))} | "
                    f"{fps} | {feet} |")
    rows += ["", "Issue 17's targets per clip, from the same JSON (fused median over interp, over detector; "
             "below trivial fusion; % of height; not worse than the tracker alone; no-keyframe fused over "
             "detector alone; fused cost over the tracker's):", "",
             "| clip | fused / interp (≤ 0.5) | fused / detector (≤ 0.6) | fused < trivial | fused % height (≤ 2.5) "
             "| fused ≤ tracker | no-key fused / detector (≤ 1) | fused cost (≤ 1.5×) |",
             "|---|---|---|---|---|---|---|---|"]
    for c in data["clips"]:
        f = c.get("fused_px_median")
        if f is None:
            continue

        def ratio(m, lim):
            v = c.get(f"{m}_px_median")
            return "—" if not v else f"{f / v:.2f} {'yes' if f / v <= lim else 'no'}"
        nk, det = c.get("nokey_fused_px_median"), c.get("detector_px_median")
        cost = c.get("fused_cost_ratio")
        rows.append(f"| {c['name']} | {ratio('interp', 0.5)} | {ratio('detector', 0.6)} | "
                    f"{'yes' if f < c['trivial_fusion_px_median'] else 'no'} | "
                    f"{c['fused_pct_height_median']:.2f} {'yes' if c['fused_pct_height_median'] <= 2.5 else 'no'} | "
                    f"{'yes' if f <= c['tracker_px_median'] else 'no'} | "
                    + ("—" if nk is None or not det else f"{nk / det:.2f} {'yes' if nk <= det else 'no'}") + " | "
                    + ("—" if cost is None else f"{cost:.2f}× {'yes' if cost <= 1.5 else 'no'}") + " |")
    return "\n".join(rows)


def main(argv):
    text = table()
    if len(argv) == 2 and argv[0] == "--write":
        with open(argv[1]) as f:
            doc = f.read()
        a, b = doc.index(BEGIN) + len(BEGIN), doc.index(END)
        doc = doc[:a] + "\n" + text + "\n" + doc[b:]
        from reenact.core.fileio import atomic_write

        with atomic_write(argv[1]) as f:
            f.write(doc)
    else:
        print(text)


if __name__ == "__main__":
    main(sys.argv[1:])
