"""``python -m bench.lipschitz``: certify a saved network (weights.npz) by
:mod:`bench.certificates.lipsdp`."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from bench.certificates.lipsdp import certify
from bench.help import command_parser


def main(argv: list[str] | None = None) -> int:
    parser = command_parser(
        "python -m bench.lipschitz",
        "Lipschitz certificates of a saved ReLU network: the product of norms, LipSDP (proven in "
        "float64), the exact constant where the network is small enough, and a sampled lower bound.",
        """examples:
  python -m bench.lipschitz outputs/by_id/RUN_ID            # the run's weights.npz
  python -m bench.lipschitz weights.npz --points z.npy      # lower bound over your own inputs

docs: docs/certificates.md""")
    parser.add_argument("weights", help="a weights.npz (arrays W0, b0, ..., WL, bL), or a run directory "
                        "that holds one (RESULTS_DIR/by_id/RUN_ID)")
    parser.add_argument("--points", help="a .npy of inputs for the lower bound (default: N(0, I))")
    parser.add_argument("--solver", default="CVXOPT", help="cvxpy solver for LipSDP (default CVXOPT)")
    args = parser.parse_args(argv)
    from bench.training.relu_net import WeightsFileError, load_weights

    path = Path(args.weights)
    if path.is_dir():
        path = path / "weights.npz"
    try:
        weights = load_weights(path)
        points = np.load(args.points, allow_pickle=False) if args.points else None
    except (WeightsFileError, OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    cert = certify(weights, points, solver=args.solver)
    exact = (f"lip_exact={cert.lip_exact:.6g} ({cert.exact_seconds:.3f} s)" if cert.lip_exact is not None
             else f"lip_exact=- ({cert.exact_status})")
    print(f"lip_pon={cert.lip_pon:.6g} lip_sdp={cert.lip_sdp:.6g} {exact} lip_lower={cert.lip_lower:.6g} "
          f"(lip_sdp by {cert.sdp_method}, solver {cert.solver_status}, {cert.seconds:.3f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
