#!/usr/bin/env bash
# Set up and start Clearcoat on its built-in defaults (catalog, car, showroom): http://127.0.0.1:8000
set -euo pipefail
cd "$(dirname "$0")/.."
CLEARCOAT_SETUP_BROWSER=0 ./scripts/setup.sh
exec .venv/bin/python -m server serve "$@"
