#!/usr/bin/env bash
# Fills the nginx templates of this folder (README.md here):
#   lensroom-nginx.sh site SERVER_NAME CERT KEY [LISTEN] [CASES_DIR]   the site, on stdout
#   lensroom-nginx.sh case CASE PORT                                   one case's location, on stdout
# LISTEN defaults to 443, CASES_DIR to /etc/nginx/lensroom-cases. A case name is what a
# lensroom@CASE instance is called: letters, digits, '-' and '_'.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
usage() { sed -n '2,6p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2; }
plain() { [[ "$1" =~ ^[A-Za-z0-9._/:-]+$ ]] || { echo "lensroom-nginx: not allowed here: '$1'" >&2; exit 2; }; }
case "${1:-}" in
  site)
    [[ $# -ge 4 && $# -le 6 ]] || usage
    for v in "${@:2}"; do plain "$v"; done
    sed -e "s|@SERVER_NAME@|$2|g" -e "s|@CERT@|$3|g" -e "s|@KEY@|$4|g" \
        -e "s|@LISTEN@|${5:-443}|g" -e "s|@CASES_DIR@|${6:-/etc/nginx/lensroom-cases}|g" \
        "$here/lensroom-site.conf.in"
    ;;
  case)
    [[ $# -eq 3 ]] || usage
    [[ "$2" =~ ^[A-Za-z0-9_-]{1,64}$ ]] || { echo "lensroom-nginx: bad case name '$2'" >&2; exit 2; }
    [[ "$3" =~ ^[0-9]{1,5}$ && "$3" -ge 1 && "$3" -le 65535 ]] || { echo "lensroom-nginx: bad port '$3'" >&2; exit 2; }
    sed -e "s|@CASE@|$2|g" -e "s|@PORT@|$3|g" "$here/case.conf.in"
    ;;
  *) usage ;;
esac
