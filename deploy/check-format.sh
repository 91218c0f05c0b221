#!/usr/bin/env bash
# The C++ sources against .clang-format (clang-format 14, Debian 12's): a ctest test and CI's fast
# check. --fix rewrites the files in place instead (`./lensroom format`).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
command -v clang-format >/dev/null || { echo "clang-format is not installed (deploy/packages.txt)" >&2; exit 1; }
mapfile -t files < <(git ls-files -- '*.cpp' '*.h')
[[ ${#files[@]} -gt 0 ]] || { echo "no C++ sources found (not a git checkout?)" >&2; exit 1; }
if [[ "${1:-}" == "--fix" ]]; then
  clang-format -i "${files[@]}"
  exit 0
fi
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
if ! clang-format --dry-run --Werror "${files[@]}" 2>"$log"; then
  grep -E '^[^ ]+:[0-9]+:[0-9]+: error' "$log" | cut -d: -f1 | sort | uniq -c >&2
  echo "these files are not formatted as .clang-format says: ./lensroom format fixes them" >&2
  exit 1
fi
echo "${#files[@]} files formatted as .clang-format says"
