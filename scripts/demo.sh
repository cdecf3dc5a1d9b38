#!/usr/bin/env bash
# `make demo`: the paper's scene, end to end, with both contact methods, then the report.
#   results/demo/seed_new      the paper's new true-transient Hertzian method (about 1 min)
#   results/demo/seed_default  the old pseudo-transient augmented-Lagrangian method
# Each folder gets report.md / report.html (Tables 3-4 against the paper, the claims,
# figures) and ParaView pictures. The demo folders are the demo's own: a rerun replaces them.
set -euo pipefail
cd "$(dirname "$0")/.."
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
FSI=.venv/bin/fsi-contact
for method in new default; do
  $FSI run "configs/seed_$method.yaml" -o "results/demo/seed_$method" --overwrite
done
$FSI report results/demo/seed_new results/demo/seed_default
$FSI paraview results/demo/seed_new --times 1 5 10
echo "demo: open results/demo/seed_new/report.html (or report.md); fields.xdmf opens in"
echo "      ParaView (Warp By Vector with 'displacement' shows the deformed configuration)"
