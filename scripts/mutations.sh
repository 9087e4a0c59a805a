#!/usr/bin/env bash
# The mutation check (issue 21): each breakage of scripts/mutations.toml applied to a temporary
# copy of the working tree, its tests run there; one line per mutation, "killed" or "survived";
# exit 1 if one survived, 2 on an error. Not part of scripts/test.sh (minutes, not seconds).
#   scripts/mutations.sh [--list] [--keep] [--no-baseline] [NAME ...]
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck source=scripts/setup_env.sh
source "$repo/scripts/setup_env.sh"
exec python "$repo/scripts/mutations.py" "$@"
