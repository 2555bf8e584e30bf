#!/usr/bin/env bash
# The live view in headless chromium (playwright-core), at desktop and tablet
# sizes, and in headless firefox-esr (puppeteer-core) against a real laminad
# scanning the simulated sphere. Screenshots and the budget figure go to
# out/view/ under the source tree (CI keeps them as artefacts).
set -eu
build=${1:?usage: live_view.sh BUILD_DIR}
source_dir=${LAMINA_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
[ -d "$source_dir/tests/protocol/view/node_modules/playwright-core" ] ||
  { echo "playwright-core is not installed: run scripts/install-deps"; exit 1; }
[ -d "$source_dir/tests/protocol/view/node_modules/puppeteer-core" ] && [ -x "${FIREFOX:-/usr/bin/firefox-esr}" ] ||
  { echo "puppeteer-core or firefox-esr is not installed: run scripts/install-deps"; exit 1; }
export LAMINA_VIEW_TIME_SCALE=${LAMINA_VIEW_TIME_SCALE:-2000}
exec node "$source_dir/tests/protocol/view/live_view_test.mjs" "$build/daemon/laminad" "$source_dir/out/view"
