#!/usr/bin/env bash
# Screenshot of `trunkstab view --serve-web` in headless Chromium (software rendering: no GPU).
#
#   scripts/viewer_screenshot.sh [--root DIR] [--subject sub-01] [--task shoulder10]
#                                [--out docs/img/viewer_shoulder10.png] [--wait 45]
#
# Serves the subject's MCAP (ROOT/build/stability/sub-XX/sub-XX.mcap) with the project's own
# viewer command, opens the rerun web viewer in `chromium --headless=new` (SwiftShader WebGL),
# waits WAIT seconds for the wasm viewer to load and draw, and saves a PNG through the DevTools
# protocol (aiohttp, already a dependency of the venv). Needs Debian's `chromium` package
# (apt-get install chromium). Stops the server and the browser it started, by their PIDs.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="${PYTHON:-$here/.venv/bin/python}"
[ -x "$py" ] || py="$(command -v python3)"
root="."
subject="sub-01"
task="shoulder10"
out=""
wait_s=45
web_port=9090
grpc_port=9876
debug_port=9222
width=1600
height=1000
while [ $# -gt 0 ]; do
    case "$1" in
        --root) root="$2"; shift 2 ;;
        --subject) subject="$2"; shift 2 ;;
        --task) task="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        --wait) wait_s="$2"; shift 2 ;;
        --web-port) web_port="$2"; shift 2 ;;
        --grpc-port) grpc_port="$2"; shift 2 ;;
        --debug-port) debug_port="$2"; shift 2 ;;
        *) echo "viewer_screenshot.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
out="${out:-$here/docs/img/viewer_${task}.png}"
browser="$(command -v chromium || command -v chromium-browser || true)"
if [ -z "$browser" ]; then
    echo "viewer_screenshot.sh: no chromium on PATH (apt-get install chromium)" >&2
    exit 2
fi

tmp="$(mktemp -d)"
server_pid=""
browser_pid=""
cleanup() {
    for pid in $browser_pid $server_pid; do
        kill "$pid" 2>/dev/null || true
        wait "$pid" 2>/dev/null || true
    done
    rm -rf "$tmp" 2>/dev/null || true
}
trap cleanup EXIT

PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}" "$py" -m pipeline.cli.view view \
    --root "$root" --subject "$subject" --task "$task" --serve-web \
    --web-port "$web_port" --grpc-port "$grpc_port" --serve-seconds "$((wait_s + 60))" \
    >"$tmp/server.log" 2>&1 &
server_pid=$!
url=""
for _ in $(seq 1 120); do
    url="$(sed -n 's/^serving .*: open \(http[^ ]*\)$/\1/p' "$tmp/server.log")"
    [ -n "$url" ] && break
    if ! kill -0 "$server_pid" 2>/dev/null; then
        cat "$tmp/server.log" >&2
        exit 2
    fi
    sleep 0.5
done
[ -n "$url" ] || { echo "viewer_screenshot.sh: the viewer server did not start" >&2; exit 1; }

"$browser" --headless=new --no-sandbox --disable-dev-shm-usage --use-angle=swiftshader \
    --enable-unsafe-swiftshader --ignore-gpu-blocklist --user-data-dir="$tmp/profile" \
    --window-size="$width,$height" --remote-debugging-port="$debug_port" about:blank \
    >"$tmp/browser.log" 2>&1 &
browser_pid=$!

mkdir -p "$(dirname "$out")"
"$py" - "$url" "$out" "$wait_s" "$debug_port" "$width" "$height" <<'PYEOF'
import asyncio
import base64
import sys

import aiohttp

url, out, wait_s, port, width, height = sys.argv[1:7]


async def main() -> None:
    async with aiohttp.ClientSession() as session:
        targets = None
        for _ in range(100):
            try:
                async with session.get(f"http://127.0.0.1:{port}/json/list") as resp:
                    targets = await resp.json()
                    break
            except aiohttp.ClientError:
                await asyncio.sleep(0.2)
        if not targets:
            raise SystemExit("viewer_screenshot.sh: chromium's DevTools endpoint did not answer")
        page = next(t for t in targets if t["type"] == "page")
        async with session.ws_connect(page["webSocketDebuggerUrl"], max_msg_size=0) as ws:
            counter = 0

            async def call(method: str, **params):
                nonlocal counter
                counter += 1
                await ws.send_json({"id": counter, "method": method, "params": params})
                while True:
                    msg = await ws.receive_json()
                    if msg.get("id") == counter:
                        return msg

            await call("Emulation.setDeviceMetricsOverride", width=int(width),
                       height=int(height), deviceScaleFactor=1, mobile=False)
            await call("Page.navigate", url=url)
            await asyncio.sleep(float(wait_s))
            shot = await call("Page.captureScreenshot", format="png")
            with open(out, "wb") as fh:
                fh.write(base64.b64decode(shot["result"]["data"]))


asyncio.run(main())
PYEOF
echo "wrote $out ($subject $task, web viewer in headless chromium, software rendering)"
