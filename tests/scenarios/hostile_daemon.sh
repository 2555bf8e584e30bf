#!/usr/bin/env bash
# laminad under hostile and careless clients (issue 17): the real daemon on
# config/demo.toml (the in-process simulated machine), raw sockets and
# http.client over loopback. The cases are in hostile_daemon.py.
#   hostile_daemon.sh BUILD_DIR [CASE...]
set -u
build=$(cd "${1:?usage: hostile_daemon.sh BUILD_DIR [CASE...]}" && pwd) || exit 1
shift
here=$(cd "$(dirname "$0")" && pwd)
source_dir=${LAMINA_SOURCE_DIR:-$(cd "$here/../.." && pwd)}
laminad=$(find "$build" -type f -name laminad -perm -u+x | head -n 1)
[ -n "$laminad" ] || { echo "FAIL: laminad not built under $build"; exit 1; }
work=$(mktemp -d /tmp/lamina-hostile.XXXXXX)
trap '[ -n "${LAMINA_E2E_KEEP:-}" ] && echo "kept $work" || rm -rf "$work"' EXIT
/usr/bin/python3 "$here/hostile_daemon.py" "$laminad" "$source_dir" "$work" "$@"
status=$?
[ $status -eq 0 ] && echo PASS || echo "FAIL ($status)"
exit $status
