"""The paper's BRDF (§5.2, Fig. 9) and value-function (§5.3, Fig. 12) validations, measured:
W2 to the reference of displacement interpolation and of linear blending on two brushed
metals (Ashikhmin-Shirley, anisotropy 0 and 60 degrees, 2,000 directions), W2 to the inputs
against t, the energy; and the score of 40 particles under our interpolated value function
and under linear reward interpolation (100 %: the reference policy)."""
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import write_json  # noqa: E402

from displacement_interpolation.core import brdf, value_functions  # noqa: E402


def main():
    t0 = time.perf_counter()
    v = brdf.anisotropic_validation(times=(0.25, 0.5, 0.75), samples=2000)
    brdf_seconds = time.perf_counter() - t0
    brdf_rows = [{k: r[k] for k in ("t", "w2_ours", "w2_linear", "ratio", "log_to_a", "log_to_b", "energy")}
                 for r in v["rows"]]
    for r in brdf_rows:
        print("brdf", {k: round(x, 4) for k, x in r.items()}, flush=True)
    t0 = time.perf_counter()
    run = value_functions.validation(times=(0.25, 0.5, 0.75), particles=40)
    vf_seconds = time.perf_counter() - t0
    vf_rows = [{"t": r["t"], "ours": r["ours"], "linear_reward": r["linear_reward"]} for r in run["rows"]]
    for r in vf_rows:
        print("value functions", {k: round(x, 2) for k, x in r.items()}, flush=True)
    write_json("applications", {"brdf": {"seconds": brdf_seconds, "samples": 2000, "rows": brdf_rows,
                                         "fit_residuals": v["fit_residuals"]},
                                "value_functions": {"seconds": vf_seconds, "states": len(run["world"].states),
                                                    "particles": 40, "rows": vf_rows}})
    assert all(r["w2_ours"] < r["w2_linear"] for r in brdf_rows), "BRDF: ours not closer than linear blending"
    assert all(r["ours"] > r["linear_reward"] for r in vf_rows), "value functions: ours below linear reward"


if __name__ == "__main__":
    main()
