"""The neutral bands of docs/findings/perturbations.md: `flexwalk neutral` for each sustained kind, the
figure of all three, and the protocol comparison (phi_c constant from t = 0 against
switched at 5 s), into reports/neutral/.

    python scripts/neutral_bands.py        # about a minute on 2 threads
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

SIZES = {
    "sustained_force_N": [-60, -50, -40, -30, -20, -10, 0, 10, 20, 30, 40],
    "ankle_scale": [1, 0.8, 0.6, 0.4, 0.2, 0],
    "slope_rad": [-0.06, -0.04, -0.02, 0, 0.02, 0.04, 0.06, 0.08],
}
FILES = {"sustained_force_N": "sustained_force", "ankle_scale": "ankle_scale", "slope_rad": "slope"}


def main() -> int:
    from kernels.params import load_reading
    from kernels.taichi_backend import TaichiBackend
    from pipeline.stages.provenance import script_provenance
    from pipeline.tools.neutral import band_figure, neutral_band, protocol_phi_f

    out = ROOT / "reports" / "neutral"
    out.mkdir(parents=True, exist_ok=True)
    be = TaichiBackend("cpu", threads=2)
    walk = load_reading("walking")
    res = []
    for kind, sizes in SIZES.items():
        r = neutral_band(walk, be, kind, sizes)
        (out / f"{FILES[kind]}.json").write_text(
            json.dumps({**r, "provenance": script_provenance()})
        )
        res.append(r)
    band_figure(res, out / "bands.png")
    proto = protocol_phi_f(walk, be)
    proto["provenance"] = script_provenance()
    (out / "protocol.json").write_text(json.dumps(proto, indent=1))
    print(json.dumps(proto))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
