#!/usr/bin/python3
"""Browser test of the head's operator page (docs/web.md), driven through Debian's chromium and selenium.

  python3 tests/web/test_browser.py --head build/bin/seamhead-head --config tests/web/head-web.yaml \
      --sim config/scenes/fixture.yaml [--port 8080] [--token test-token] [--screenshot out.png]

Starts `seamhead-head --config <cfg> --sim <scene>` (or, with --url, uses a server that already runs), opens the
page in headless chromium and checks:
  a. the page loads without console errors (also before the first scan: nothing may 404 loudly);
  b. a trigger from the page (token typed, #btn-trigger) is accepted and the state machine moves to
     capturing/processing and on to result ready with a new scan id;
  c. the 3-D canvas shows the scan: enough non-background pixels, and they lie where the workpiece projects;
  d. a click near a true vertex of the fixture's box in #left-img gives its 3-D position within 1.5 mm;
  e. a command without the token (and one with a wrong token) is refused with 401, shown in #message, and the
     state machine does not move;
  f. (--screenshot) a screenshot of the page.
Exit status: 0 all passed, 1 a check failed, 77 skipped (chromium, chromedriver, selenium or python3-yaml missing).
"""
import argparse
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

SKIP = 77
HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(os.path.dirname(HERE))
CHROMIUM = '/usr/bin/chromium'
CHROMEDRIVER = '/usr/bin/chromedriver'
# Chromium 156: --use-gl=swiftshader gives no WebGL at all; ANGLE on SwiftShader (Vulkan) does, and since the
# automatic software fallback is gone it has to be asked for with --enable-unsafe-swiftshader.
CHROME_FLAGS = ['--headless=new', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
                '--disable-background-networking', '--disable-component-update', '--disable-sync',
                '--disable-extensions', '--disable-dev-shm-usage', '--use-angle=swiftshader',
                '--enable-unsafe-swiftshader', '--window-size=1600,1000', '--force-device-scale-factor=1']
BG = (0x0b, 0x0e, 0x12)   # the 3-D view's clear colour (app.js BG)


def skip(what):
    print('SKIP: %s' % what, flush=True)
    sys.exit(SKIP)


# selenium and yaml come from Debian (python3-selenium, python3-yaml): a python3 earlier on PATH (pyenv, a venv)
# does not see them, so run again under the system's interpreter before giving up.
try:
    import yaml
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
except ImportError as e:
    if os.path.realpath(sys.executable) != os.path.realpath('/usr/bin/python3') and os.path.exists('/usr/bin/python3') \
            and not os.environ.get('SEAMHEAD_WEBTEST_REEXEC'):
        os.environ['SEAMHEAD_WEBTEST_REEXEC'] = '1'
        os.execv('/usr/bin/python3', ['/usr/bin/python3'] + sys.argv)
    skip('python module %s (apt-get install python3-selenium python3-yaml)' % e.name)


# ------------------------------------------------------------------------------------------------ results

class Checks:
    def __init__(self):
        self.results = []

    def record(self, name, ok, detail=''):
        self.results.append((name, ok, detail))
        print('%s: %s%s' % ('PASS' if ok else 'FAIL', name, (' — ' + detail) if detail else ''), flush=True)
        return ok

    def failed(self):
        return [r for r in self.results if not r[1]]


# ------------------------------------------------------------------------------------------------ geometry

def rot_deg(r):
    """R = Rz * Ry * Rx (docs/config.md, algo/geometry.h), angles in degrees."""
    rx, ry, rz = (math.radians(a) for a in r)
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    Rx = [[1, 0, 0], [0, cx, -sx], [0, sx, cx]]
    Ry = [[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]
    Rz = [[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]
    return matmul(Rz, matmul(Ry, Rx))


def matmul(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def apply(R, t, p):
    return [t[i] + sum(R[i][k] * p[k] for k in range(3)) for i in range(3)]


def apply_inv(R, t, p):
    d = [p[i] - t[i] for i in range(3)]
    return [sum(R[k][i] * d[k] for k in range(3)) for i in range(3)]


def sub(a, b):
    return [a[i] - b[i] for i in range(3)]


def norm(a):
    return math.sqrt(sum(x * x for x in a))


def scene_objects(scene_path):
    scene = yaml.safe_load(open(scene_path))
    objs = []
    for o in scene.get('objects', []):
        objs.append({'type': o['type'], 'size': o.get('size_mm'), 'R': rot_deg(o.get('rotation_deg', [0, 0, 0])),
                     't': o.get('position_mm', [0, 0, 0])})
    return objs


def box_vertices(box):
    sx, sy, sz = box['size']
    return [apply(box['R'], box['t'], [(0.5 if v & 1 else -0.5) * sx, (0.5 if v & 2 else -0.5) * sy,
                                       (0.5 if v & 4 else -0.5) * sz]) for v in range(8)]


def camera_centres(rig_path):
    """Left and right camera centres in the robot frame: mount * head_from_cam (cameras at x = -+baseline/2)."""
    rig = yaml.safe_load(open(rig_path))
    b = float(rig['cameras']['baseline_mm'])
    mount = rig.get('mount', {})
    R = rot_deg(mount.get('rotation_deg', [0, 0, 0]))
    t = mount.get('position_mm', [0, 0, 0])
    return [apply(R, t, [-0.5 * b, 0, 0]), apply(R, t, [0.5 * b, 0, 0])]


def occluded(objs, origin, target):
    """Does any scene object cut the segment origin -> target before 0.5 mm short of the target?"""
    d = sub(target, origin)
    dist = norm(d)
    d = [x / dist for x in d]
    for o in objs:
        lo = apply_inv(o['R'], o['t'], origin)
        ld = [sum(o['R'][k][i] * d[k] for k in range(3)) for i in range(3)]   # R^T d
        if o['type'] == 'box':
            tmin, tmax = -1e18, 1e18
            hit = True
            for i in range(3):
                h = 0.5 * o['size'][i]
                if abs(ld[i]) < 1e-12:
                    if abs(lo[i]) > h:
                        hit = False
                        break
                    continue
                t1, t2 = (-h - lo[i]) / ld[i], (h - lo[i]) / ld[i]
                tmin, tmax = max(tmin, min(t1, t2)), min(tmax, max(t1, t2))
            if hit and tmin <= tmax and tmax > 1e-6 and max(tmin, 1e-6) < dist - 0.5:
                return True
        elif o['type'] == 'plane':
            if abs(ld[2]) < 1e-12:
                continue
            t = -lo[2] / ld[2]
            if 1e-6 < t < dist - 0.5:
                x, y = lo[0] + t * ld[0], lo[1] + t * ld[1]
                if abs(x) <= 0.5 * o['size'][0] and abs(y) <= 0.5 * o['size'][1]:
                    return True
    return False


# ------------------------------------------------------------------------------------------------ HTTP

def http_json(url, timeout=3.0):
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return json.loads(r.read().decode())


def wait_for(cond, timeout, step=0.1):
    end = time.time() + timeout
    while True:
        v = cond()
        if v:
            return v
        if time.time() > end:
            return None
        time.sleep(step)


def port_answers(port):
    import socket
    try:
        with socket.create_connection(('127.0.0.1', port), timeout=0.5):
            return True
    except OSError:
        return False


def logged_port(log_path):
    try:
        m = re.search(r'operator page on http://[^\s/]*:(\d+)/', open(log_path, errors='replace').read())
    except OSError:
        return None
    return int(m.group(1)) if m else None


def config_port(path):
    try:
        cfg = yaml.safe_load(open(path)) or {}
        return int((cfg.get('web') or {}).get('port', 8080))
    except Exception:
        return 8080


# ------------------------------------------------------------------------------------------------ main

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--head', default=os.path.join(SOURCE, 'build/bin/seamhead-head'), help='seamhead-head')
    ap.add_argument('--config', default=os.path.join(HERE, 'head-web.yaml'), help='head configuration (web enabled)')
    ap.add_argument('--sim', default=os.path.join(SOURCE, 'config/scenes/fixture.yaml'), help='scene (the fixture)')
    ap.add_argument('--rig', default=os.path.join(SOURCE, 'config/rig.yaml'), help='the simulated rig (camera centres)')
    ap.add_argument('--port', type=int, default=None,
                    help='the port the head serves the page on (default: web.port of --config; 0 there: the port '
                         'the head logs)')
    ap.add_argument('--token', default='test-token', help='web.token of --config')
    ap.add_argument('--url', default=None, help='use a server that already runs at this URL (no --head started)')
    ap.add_argument('--screenshot', default=None, help='write a screenshot of the page here')
    ap.add_argument('--timeout', type=float, default=60, help='seconds to wait for a scan')
    ap.add_argument('--chromium', default=CHROMIUM, help='the browser (Debian chromium)')
    ap.add_argument('--chromedriver', default=CHROMEDRIVER, help='its driver (Debian chromium-driver)')
    args = ap.parse_args()

    for path, what in ((args.chromium, 'chromium (apt-get install chromium)'),
                       (args.chromedriver, 'chromedriver (apt-get install chromium-driver)')):
        if not os.access(path, os.X_OK):
            skip(what + ': ' + path + ' missing')

    checks = Checks()
    tmp = tempfile.mkdtemp(prefix='seamhead-webtest-')
    head = None
    driver = None
    head_log = os.path.join(tmp, 'head.log')
    try:
        # ---- the head
        if args.url:
            base = args.url.rstrip('/')
        else:
            if not os.access(args.head, os.X_OK):
                checks.record('head starts', False, args.head + ' is missing')
                return finish(checks)
            port = args.port if args.port is not None else config_port(args.config)
            if port and port_answers(port):
                checks.record('head starts', False, 'port %d is in use already (another head?)' % port)
                return finish(checks)
            cmd = [args.head, '--config', args.config, '--sim', args.sim]
            print('starting: ' + ' '.join(cmd), flush=True)
            head = subprocess.Popen(cmd, stdout=open(head_log, 'w'), stderr=subprocess.STDOUT, cwd=tmp,
                                    start_new_session=True)
            if not port:   # web.port 0: any free port, which the head logs
                port = wait_for(lambda: logged_port(head_log) or (head.poll() is not None and -1), 60, 0.1)
                if not port or port < 0:
                    checks.record('head starts', False, 'no "operator page on http://...:<port>/" line in its log')
                    return finish(checks, head_log)
            base = 'http://127.0.0.1:%d' % port

        def status():
            try:
                return http_json(base + '/api/status', 2.0)
            except (urllib.error.URLError, OSError, ValueError):
                return None

        def head_gone():
            return head is not None and head.poll() is not None

        st = wait_for(lambda: status() or head_gone(), 60, 0.2)
        if not isinstance(st, dict):
            checks.record('head serves /api/status', False, 'no answer from %s/api/status%s' % (
                base, ' (head exited %s)' % head.returncode if head_gone() else ''))
            return finish(checks, head_log)
        print('head up at %s: state %s, control %s, commands %s, latest %s' % (
            base, st.get('state'), st.get('control'), st.get('commands'),
            (st.get('latest') or {}).get('scan_id')), flush=True)

        # ---- the browser
        opts = webdriver.ChromeOptions()
        opts.binary_location = args.chromium
        for a in CHROME_FLAGS + ['--user-data-dir=' + os.path.join(tmp, 'profile')]:
            opts.add_argument(a)
        opts.set_capability('goog:loggingPrefs', {'browser': 'ALL'})
        try:
            driver = webdriver.Chrome(service=Service(args.chromedriver, log_path=os.path.join(tmp, 'chromedriver.log')),
                                      options=opts)
        except Exception as e:
            checks.record('chromium starts', False, str(e).splitlines()[0] if str(e) else repr(e))
            return finish(checks, head_log)
        driver.set_window_size(1600, 1000)
        driver.set_script_timeout(30)
        console = []   # every browser log entry of the run

        def drain_log(phase):
            for e in driver.get_log('browser'):
                e['phase'] = phase
                console.append(e)

        def severe(phase_filter=None, allow=None):
            out = []
            for e in console:
                if e.get('level') != 'SEVERE' or (phase_filter and e['phase'] not in phase_filter):
                    continue
                if allow and allow(e):
                    continue
                out.append(e)
            return out

        def js(script, *a):
            return driver.execute_script(script, *a)

        driver.get(base + '/')
        ok = wait_for(lambda: js('return !!(window.seamhead && window.seamhead.lastStatus)'), 15)
        if not ok:
            drain_log('load')
            checks.record('a. page loads without console errors', False, 'window.seamhead.lastStatus never set; log: %s'
                          % [e['message'] for e in console][:5])
            return finish(checks, head_log)
        time.sleep(2.0)   # a few polls, before and (if there is one) after loading the latest scan
        if js('return window.seamhead.loadedScanId') is not None:
            wait_for(lambda: js('return window.seamhead.sceneReady || window.seamhead.webgl === false'), 20)
        drain_log('load')
        bad = severe(['load'])
        webgl = js('return window.seamhead.webgl')
        checks.record('a. page loads without console errors', not bad and webgl is True,
                      ('%d SEVERE: %s' % (len(bad), [e['message'][:200] for e in bad][:5]) if bad else
                       'no SEVERE entries') + ('' if webgl is True else '; WebGL unavailable (%r)' % webgl))

        # ---- b. trigger from the page
        st0 = status() or {}
        old_id = (st0.get('latest') or {}).get('scan_id')
        tok = driver.find_element(By.ID, 'token')
        tok.clear()
        tok.send_keys(args.token)
        js('window.seamhead.lastCommand = null')
        driver.find_element(By.ID, 'btn-trigger').click()
        seen = []
        new_id = None
        end = time.time() + args.timeout
        while time.time() < end:
            s = status()
            if s:
                if not seen or seen[-1] != s.get('state'):
                    seen.append(s.get('state'))
                lid = (s.get('latest') or {}).get('scan_id')
                if lid is not None and lid != old_id and s.get('state') == 'result ready':
                    new_id = lid
                    break
                if s.get('state') == 'fault':
                    break
            time.sleep(0.05)
        msg = driver.find_element(By.ID, 'message').text
        lc = js('return window.seamhead.lastCommand') or {}
        page_state = wait_for(lambda: js('var s = window.seamhead.lastStatus; return s && s.latest && '
                                         's.latest.scan_id === arguments[0] ? s.state : null', new_id), 5) \
            if new_id is not None else None
        moved = any(x in ('capturing', 'processing') for x in seen)
        ok_b = (lc.get('status') == 200 and 'accepted' in msg and moved and new_id is not None and
                page_state == 'result ready')
        checks.record('b. trigger from the page is accepted and the state machine moves', ok_b,
                      'answer %s, message "%s", states %s, scan id %s -> %s, page shows %s' % (
                          lc.get('status'), msg, ' -> '.join(map(str, seen)), old_id, new_id, page_state))
        drain_log('trigger')

        # ---- c. the 3-D canvas shows the scan
        if new_id is None:
            checks.record('c. the 3-D view shows the scan', False, 'no new scan (b failed)')
        else:
            ready = wait_for(lambda: js('return window.seamhead.sceneReady && '
                                        'window.seamhead.renderedScanId === arguments[0]', new_id), 30)
            objs = scene_objects(args.sim)
            boxes = [o for o in objs if o['type'] == 'box']
            centre = boxes[0]['t'] if boxes else [0, 0, 0]
            js('window.seamhead.fitView()')
            stats = js(CANVAS_STATS, list(BG), centre) if ready else None
            if not stats or stats.get('error'):
                checks.record('c. the 3-D view shows the scan', False, 'sceneReady %s, %s' % (ready, stats))
            else:
                w, h = stats['w'], stats['h']
                frac = stats['count'] / float(w * h)
                x0, y0, x1, y1 = stats['bbox']
                bcx, bcy = (x0 + x1) / 2.0 / w, (y0 + y1) / 2.0 / h
                px = stats['centre_px']
                ok_c = (frac > 0.02 and 0.25 < bcx < 0.75 and 0.25 < bcy < 0.75 and px is not None and
                        x0 <= px[0] <= x1 and y0 <= px[1] <= y1 and stats['centre_fill'] > 0.3)
                checks.record('c. the 3-D view shows the scan', ok_c,
                              '%d points, %.1f %% of %dx%d px differ from the background, bbox (%d,%d)-(%d,%d) '
                              'centred at (%.2f, %.2f) of the canvas; the box centre projects to %s, %.0f %% '
                              'filled around it' % (stats['points'], 100 * frac, w, h, x0, y0, x1, y1, bcx, bcy,
                                                    px and '(%.0f, %.0f)' % tuple(px), 100 * stats['centre_fill']))
        drain_log('render')

        # ---- d. click-to-measure on the fixture's true vertices
        check_measure(args, checks, driver, js, base, status)
        drain_log('measure')

        bad = severe(['trigger', 'render', 'measure'])
        checks.record('a. no console errors while scanning, rendering and measuring', not bad,
                      '%d SEVERE: %s' % (len(bad), [e['message'][:200] for e in bad][:5]) if bad else
                      'no SEVERE entries')

        # ---- e. commands without (or with a wrong) token are refused
        for label, value in (('without the token', ''), ('with a wrong token', 'wrong-' + args.token)):
            s0 = status() or {}
            tok = driver.find_element(By.ID, 'token')
            tok.clear()
            if value:
                tok.send_keys(value)
            js('window.seamhead.lastCommand = null')
            driver.find_element(By.ID, 'btn-trigger').click()
            got = wait_for(lambda: js('return window.seamhead.lastCommand'), 5) or {}
            msg = wait_for(lambda: (lambda t: t if '401' in t else None)(driver.find_element(By.ID, 'message').text),
                           3) or driver.find_element(By.ID, 'message').text
            states = set()
            end = time.time() + 1.5
            while time.time() < end:
                s = status()
                if s:
                    states.add(s.get('state'))
                time.sleep(0.05)
            s1 = status() or {}
            same = (s0.get('scan_id') == s1.get('scan_id') and
                    (s0.get('latest') or {}).get('scan_id') == (s1.get('latest') or {}).get('scan_id') and
                    s0.get('scans_completed') == s1.get('scans_completed') and
                    not (states & {'capturing', 'processing'}))
            ok_e = got.get('status') == 401 and '401' in msg and 'refused' in msg and same
            checks.record('e. a command %s is refused (401) and nothing moves' % label, ok_e,
                          'answer %s %s, message "%s", states %s, scan id %s -> %s' % (
                              got.get('status'), json.dumps(got.get('body')), msg, sorted(map(str, states)),
                              (s0.get('latest') or {}).get('scan_id'), (s1.get('latest') or {}).get('scan_id')))
        drain_log('refusal')
        bad = severe(['refusal'], allow=lambda e: '/api/command' in e['message'] and '401' in e['message'])
        checks.record('a. no console errors besides the refused commands\' 401', not bad,
                      '%d SEVERE: %s' % (len(bad), [e['message'][:200] for e in bad][:5]) if bad else
                      'only the expected 401 entries')

        # ---- f. screenshot
        if args.screenshot:
            js('document.getElementById("token").value = ""')
            ok_f = driver.save_screenshot(args.screenshot)
            checks.record('f. screenshot', bool(ok_f), args.screenshot)
        return finish(checks, head_log if checks.failed() else None)
    finally:
        if driver is not None:
            try:
                driver.quit()
            except Exception:
                pass
        if head is not None and head.poll() is None:
            head.send_signal(signal.SIGTERM)
            try:
                head.wait(20)
            except subprocess.TimeoutExpired:
                head.kill()
                head.wait()
        shutil.rmtree(tmp, ignore_errors=True)


# The WebGL canvas copied into a 2-D canvas: pixels that differ from the clear colour, their bounding box, and
# how much of a 21x21 px window around the projection of the given point (the box centre) is covered.
CANVAS_STATS = r'''
const bg = arguments[0], centre = arguments[1];
const c = document.querySelector('#view3d canvas');
if (!c) return {error: 'no canvas in #view3d'};
const w = c.width, h = c.height;
const cc = document.createElement('canvas');
cc.width = w; cc.height = h;
const g = cc.getContext('2d');
g.drawImage(c, 0, 0);
const d = g.getImageData(0, 0, w, h).data;
let count = 0, x0 = w, y0 = h, x1 = -1, y1 = -1;
const differs = (i) => Math.max(Math.abs(d[i] - bg[0]), Math.abs(d[i + 1] - bg[1]), Math.abs(d[i + 2] - bg[2])) > 24;
for (let y = 0; y < h; ++y)
  for (let x = 0; x < w; ++x)
    if (differs(4 * (y * w + x))) {
      ++count;
      if (x < x0) x0 = x; if (x > x1) x1 = x; if (y < y0) y0 = y; if (y > y1) y1 = y;
    }
const p = window.seamhead.project3d(centre[0], centre[1], centre[2]);
let fill = 0;
let px = null;
if (p) {
  const k = w / c.clientWidth;
  px = [p[0] * k, p[1] * k];
  let n = 0, m = 0;
  for (let y = Math.round(px[1]) - 10; y <= Math.round(px[1]) + 10; ++y)
    for (let x = Math.round(px[0]) - 10; x <= Math.round(px[0]) + 10; ++x) {
      if (x < 0 || y < 0 || x >= w || y >= h) continue;
      ++n; if (differs(4 * (y * w + x))) ++m;
    }
  fill = n ? m / n : 0;
}
return {w, h, count, bbox: [x0, y0, x1, y1], centre_px: px, centre_fill: fill, points: window.seamhead.cloudPoints};
'''


def check_measure(args, checks, driver, js, base, status):
    name = 'd. click-to-measure on fixture vertices within 1.5 mm'
    st = status() or {}
    latest = st.get('latest') or {}
    if not latest:
        checks.record(name, False, 'no scan')
        return
    W, H = latest.get('image_size') or [1280, 1024]
    objs = scene_objects(args.sim)
    boxes = [o for o in objs if o['type'] == 'box']
    if not boxes:
        checks.record(name, False, 'the scene %s has no box' % args.sim)
        return
    centres = camera_centres(args.rig)
    candidates = []
    for box in boxes:
        for v in box_vertices(box):
            if any(occluded(objs, c, v) for c in centres):
                continue
            try:
                pr = http_json(base + '/api/project?xyz=%.4f,%.4f,%.4f' % tuple(v))
            except Exception as e:
                checks.record(name, False, '/api/project: %s' % e)
                return
            l, r = pr.get('left_px'), pr.get('right_px')
            if not (l and r and 20 <= l[0] <= W - 21 and 20 <= l[1] <= H - 21 and 0 <= r[0] < W):
                continue
            candidates.append((v, l))
    candidates.sort(key=lambda c: -c[0][2])   # nearest the head first
    if not candidates:
        checks.record(name, False, 'no box vertex seen by both cameras inside the image')
        return
    img = driver.find_element(By.ID, 'left-img')
    wait_for(lambda: js('return arguments[0].complete && arguments[0].naturalWidth > 0', img), 10)
    driver.find_element(By.ID, 'btn-clear').click()
    lines, errors, refused, measured = [], [], 0, 0
    for k, (truth, l) in enumerate(candidates[:3]):
        rect = js('const r = arguments[0].getBoundingClientRect(); return [r.left, r.top, r.width, r.height];', img)
        # Full-resolution px (pixel centres at integers) -> CSS px in the viewport, then the offset from the point
        # the driver calls the element's centre (W3C: the in-view centre, floored) that Selenium 4 offsets from.
        x = rect[0] + (l[0] + 0.5) / W * rect[2]
        y = rect[1] + (l[1] + 0.5) / H * rect[3]
        ox = x - math.floor(rect[0] + rect[2] / 2.0)
        oy = y - math.floor(rect[1] + rect[3] / 2.0)
        seq = js('return window.seamhead.measureSeq')
        ActionChains(driver).move_to_element_with_offset(img, int(round(ox)), int(round(oy))).click().perform()
        got = wait_for(lambda: js('const s = window.seamhead; return s.measureSeq > arguments[0] && s.lastMeasure && '
                                  's.lastMeasure.points.length === arguments[1] ? s.lastMeasure : null', seq, k + 1), 15)
        if not got:
            lines.append('vertex (%.1f %.1f %.1f): no measurement (%s)' % (
                tuple(truth) + (js('return window.seamhead.measureError'),)))
            refused += 1
            continue
        p = got['points'][k]
        if not p.get('ok'):
            refused += 1
            lines.append('vertex (%.1f %.1f %.1f) at (%.1f, %.1f) px: refused: %s' % (tuple(truth) + tuple(l) + (p.get('error'),)))
            continue
        e = norm(sub(p['position_mm'], truth))
        errors.append(e)
        measured += 1
        lines.append('vertex (%.1f %.1f %.1f) at (%.1f, %.1f) px, clicked (%.1f, %.1f): (%.2f %.2f %.2f) +- %.2f mm, '
                     'error %.3f mm' % (tuple(truth) + tuple(l) + tuple(p['click_px']) + tuple(p['position_mm']) +
                                        (p.get('sigma_mm', float('nan')), e)))
    m = js('return window.seamhead.lastMeasure') or {}
    pts = m.get('points') or []
    if len(pts) >= 2 and pts[0].get('ok') and pts[1].get('ok') and m.get('distance_mm'):
        true_d = norm(sub(candidates[0][0], candidates[1][0]))
        lines.append('distance P1-P2 %.2f +- %.2f mm (true %.2f mm)' % (
            m['distance_mm'].get('value'), m['distance_mm'].get('sigma_mm'), true_d))
        if abs(m['distance_mm'].get('value') - true_d) > 1.5:
            errors.append(abs(m['distance_mm'].get('value') - true_d))
    shown = driver.find_element(By.ID, 'measure-list').text
    listed = measured == 0 or 'P1' in shown
    for line in lines:
        print('    ' + line)
    ok = measured >= 1 and refused <= 1 and all(e <= 1.5 for e in errors) and listed
    checks.record(name, ok, '%d of %d clicked vertices measured, max error %s mm%s' % (
        measured, min(3, len(candidates)), '%.3f' % max(errors) if errors else '-',
        '' if listed else '; #measure-list does not show them'))


def finish(checks, log_path=None):
    if log_path and os.path.exists(log_path):
        tail = open(log_path, errors='replace').read().splitlines()[-30:]
        print('--- head log (last lines) ---\n' + '\n'.join(tail))
    failed = checks.failed()
    passed = len(checks.results) - len(failed)
    print('browser test: %d passed, %d failed' % (passed, len(failed)), flush=True)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
