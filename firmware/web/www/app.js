// seamhead operator page: status, live images, 3-D view, click-to-measure, scan control.
// Plain JavaScript, no build step. three.js r111 (Debian libjs-three) as the global THREE.
// API: docs/web.md. result.json: docs/result.md.
'use strict';

(function () {
  const POLL_MS = 500;
  const IMAGE_SCALE = 2;          // the live images are shown at this down-scaling
  const SEARCH_RADIUS_PX = 8;     // click-to-measure search radius (full-resolution px)
  const MAX_CLICKS = 3;
  const BG = 0x0b0e12;            // the 3-D view's background (tests compare pixels against it)
  const TOKEN_KEY = 'seamhead.token';
  const STAGES = ['capture', 'rectify', 'match', 'filter', 'smooth', 'triangulate', 'mesh', 'segment', 'fit',
    'seam_detect', 'seam_match', 'seam_path'];
  const STAGE_COLOURS = ['#b86e00', '#8a6d3b', '#1f6fb5', '#2f8f9d', '#4a7fb0', '#3f9e5a', '#6aa84f', '#8e63b5',
    '#b5638e', '#c0504d', '#d07a4a', '#d0a14a'];
  const SEAM_COLOURS = { butt: 0xff4040, fillet: 0x40e060, lap: 0x40e0e0, saddle: 0xffe040 };
  const PRIM_COLOURS = [0xf0a020, 0x4fb3ff, 0xff70c0, 0x9be15d, 0xc080ff, 0xffd24f, 0x5fe0c8, 0xff8a5c];
  const MEASURE_COLOUR = 0xff40ff;
  const CORNER_COLOUR = 0x40e0ff;

  const $ = (id) => document.getElementById(id);

  // For tests and for a person with the browser's console.
  const sh = window.seamhead = {
    lastStatus: null,
    lastMeasure: null,
    lastCorners: null,
    lastResult: null,
    lastCommand: null,
    sceneReady: false,
    renderedScanId: null,
    loadedScanId: null,
    measureSeq: 0,
    clicks: [],
    webgl: null,
    cloudPoints: 0,
    fitView: () => fitView(),
    // CSS px in the 3-D view of a robot-frame point (null when behind the camera).
    project3d: (x, y, z) => project3d(x, y, z),
  };

  // ---------------------------------------------------------------- HTTP helpers (never throw)

  function timeoutSignal(ms) {
    const c = new AbortController();
    const t = setTimeout(() => c.abort(), ms);
    return { signal: c.signal, done: () => clearTimeout(t) };
  }

  function errorText(status, body) {
    if (body && typeof body === 'object' && body.error) return String(body.error);
    if (typeof body === 'string' && body.trim()) return body.trim().split('\n')[0].slice(0, 200);
    return 'HTTP ' + status;
  }

  async function fetchJson(url, opts, timeoutMs) {
    const t = timeoutSignal(timeoutMs || 5000);
    try {
      const res = await fetch(url, Object.assign({ cache: 'no-store', signal: t.signal }, opts || {}));
      const text = await res.text();
      let body = text;
      try { body = text ? JSON.parse(text) : null; } catch (e) { /* not JSON: keep the text */ }
      return { ok: res.ok, status: res.status, body, scanId: headerScanId(res), error: res.ok ? null : errorText(res.status, body) };
    } catch (e) {
      return { ok: false, status: 0, body: null, scanId: null, error: e && e.name === 'AbortError' ? 'timeout' : 'no answer (' + (e && e.message || e) + ')' };
    } finally {
      t.done();
    }
  }

  async function fetchBin(url, timeoutMs) {
    const t = timeoutSignal(timeoutMs || 20000);
    try {
      const res = await fetch(url, { cache: 'no-store', signal: t.signal });
      if (!res.ok) {
        const text = await res.text();
        let body = text;
        try { body = JSON.parse(text); } catch (e) { /* keep text */ }
        return { ok: false, status: res.status, buf: null, scanId: headerScanId(res), error: errorText(res.status, body) };
      }
      return { ok: true, status: res.status, buf: await res.arrayBuffer(), scanId: headerScanId(res), error: null };
    } catch (e) {
      return { ok: false, status: 0, buf: null, scanId: null, error: e && e.name === 'AbortError' ? 'timeout' : 'no answer (' + (e && e.message || e) + ')' };
    } finally {
      t.done();
    }
  }

  function headerScanId(res) {
    const h = res.headers.get('X-Scan-Id');
    if (h === null || h === '') return null;
    const n = Number(h);
    return Number.isFinite(n) ? n : null;
  }

  // ---------------------------------------------------------------- small formatting helpers

  const fmt = (x, d) => (typeof x === 'number' && Number.isFinite(x) ? x.toFixed(d === undefined ? 2 : d) : '—');
  const fmtVec = (v, d) => (Array.isArray(v) ? v.map((x) => fmt(x, d === undefined ? 2 : d)).join(', ') : '—');

  function el(tag, cls, text) {
    const e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined) e.textContent = text;
    return e;
  }

  function setText(id, text, cls) {
    const e = $(id);
    if (!e) return;
    e.textContent = text;
    if (cls !== undefined) e.className = cls;
  }

  function slug(s) { return String(s || 'unknown').toLowerCase().replace(/[^a-z0-9]+/g, '-'); }

  function showMessage(text, kind) {
    const m = $('message');
    const t = new Date();
    const hh = String(t.getHours()).padStart(2, '0') + ':' + String(t.getMinutes()).padStart(2, '0') + ':' +
      String(t.getSeconds()).padStart(2, '0');
    m.textContent = hh + '  ' + text;
    m.className = 'message ' + (kind || 'info');
  }

  // ---------------------------------------------------------------- status polling

  let lastPollOk = 0;
  let heartbeatValue = null;
  let heartbeatSince = 0;
  let linkDownSince = 0;
  let jobFieldSet = false;

  function imageSize() {
    const l = sh.lastStatus && sh.lastStatus.latest;
    if (l && Array.isArray(l.image_size) && l.image_size[0] > 0) return l.image_size;
    const img = $('left-img');
    if (img.naturalWidth > 0) return [img.naturalWidth * IMAGE_SCALE, img.naturalHeight * IMAGE_SCALE];
    return [1280, 1024];
  }

  async function poll() {
    const r = await fetchJson('/api/status', {}, 2000);
    const now = performance.now();
    if (r.ok && r.body && typeof r.body === 'object') {
      lastPollOk = now;
      linkDownSince = 0;
      sh.lastStatus = r.body;
      try {
        renderStatus(r.body, now);
        checkScan(r.body);
      } catch (e) {
        showMessage('page error: ' + e.message, 'err');
      }
    } else {
      if (!linkDownSince) linkDownSince = now;
      setText('link', 'lost ' + ((now - linkDownSince) / 1000).toFixed(0) + ' s: ' + r.error, 'v bad');
    }
    setTimeout(poll, linkDownSince ? 2000 : POLL_MS);   // a lost link is retried more slowly
  }

  function renderStatus(s, now) {
    setText('state', s.state || '—', 'v state state-' + slug(s.state));
    // Exposure done while the pipeline still runs: the robot may move on.
    setText('exposure', s.busy && s.exposure_done ? 'exposure done' : '', 'v warn');
    if (s.fault) {
      setText('fault', (s.fault_code !== undefined ? s.fault_code + ' ' : '') + (s.fault_name || 'fault'), 'v bad');
    } else {
      setText('fault', 'none' + (s.fault_count ? ' (' + s.fault_count + ' so far)' : ''), 'v good');
    }
    const latestId = s.latest ? s.latest.scan_id : null;
    let scanText = latestId === null ? 'none yet' : String(latestId);
    if (s.busy && s.scan_id !== undefined && s.scan_id !== latestId) scanText += ' (scanning ' + s.scan_id + ')';
    setText('scan-id', scanText, 'v');
    setText('job', s.job_id !== undefined ? String(s.job_id) : '—', 'v');
    // docs/web.md names it "local"; a server may spell it out ("local operator").
    const pageInControl = /^local\b/.test(String(s.control || ''));
    setText('control', s.control || '—', 'v ' + (pageInControl ? 'good' : 'warn'));
    const cmdOn = s.commands === 'token';
    setText('commands', cmdOn ? (pageInControl ? 'enabled (token)' : 'token, not in control') : 'off',
      'v ' + (cmdOn && pageInControl ? 'good' : 'warn'));
    for (const id of ['btn-trigger', 'btn-abort', 'btn-ack', 'btn-job']) $(id).disabled = !cmdOn;
    let hint = '';
    if (!cmdOn) hint = 'commands from the page are off (web.token is empty): viewing only';
    else if (!pageInControl) hint = (s.control || 'another link') + ' holds control: page commands are refused (reason 2)';
    setText('control-hint', hint, 'muted');

    if (!jobFieldSet && Number.isInteger(s.job_id)) {
      jobFieldSet = true;
      if (document.activeElement !== $('job-id')) $('job-id').value = String(s.job_id);
    }
    if (s.heartbeat !== heartbeatValue) {
      heartbeatValue = s.heartbeat;
      heartbeatSince = now;
    }
    const hbAge = (now - heartbeatSince) / 1000;
    setText('heartbeat', String(s.heartbeat) + (hbAge > 1.5 ? ' (stalled ' + hbAge.toFixed(0) + ' s)' : ''),
      'v ' + (hbAge > 1.5 ? 'bad' : ''));
    setText('link', 'ok', 'v good');

    const o = s.last_outcome;
    if (o && typeof o === 'object' && o.seq === 0 && (o.command === 'none' || !o.command)) {
      setText('outcome', 'no command yet', 'muted');
    } else if (o && typeof o === 'object') {
      setText('outcome', 'last command: ' + (o.command || '?') + ' from ' + (o.source || '?') + ' (seq ' + o.seq + '): ' +
        (o.accepted ? 'accepted' : 'refused: ' + o.reason + ' (' + o.reason_code + ')'), 'muted');
    }
    renderTimings(s.latest);
  }

  let timingsFor = undefined;
  function renderTimings(latest) {
    const key = latest ? latest.scan_id : null;
    if (key === timingsFor) return;
    timingsFor = key;
    const bar = $('timing-bar');
    bar.textContent = '';
    if (!latest || !latest.timings_ms) {
      setText('timing-total', '—', 'v');
      $('timings').title = 'no scan yet';
      return;
    }
    const t = latest.timings_ms;
    const names = STAGES.filter((k) => typeof t[k] === 'number')
      .concat(Object.keys(t).filter((k) => k !== 'total' && !STAGES.includes(k) && typeof t[k] === 'number'));
    const sum = names.reduce((a, k) => a + Math.max(0, t[k]), 0) || 1;
    const lines = [];
    names.forEach((k, i) => {
      const ms = Math.max(0, t[k]);
      lines.push(k + ': ' + ms.toFixed(1) + ' ms');
      if (ms <= 0) return;
      const s = el('span');
      s.style.width = (100 * ms / sum).toFixed(3) + '%';
      s.style.background = STAGE_COLOURS[STAGES.indexOf(k) >= 0 ? STAGES.indexOf(k) : i % STAGE_COLOURS.length];
      s.title = k + ' ' + ms.toFixed(1) + ' ms';
      bar.appendChild(s);
    });
    const top = names.slice().sort((a, b) => t[b] - t[a]).slice(0, 3).map((k) => k + ' ' + t[k].toFixed(0));
    const total = typeof t.total === 'number' ? t.total : sum;
    setText('timing-total', 'total ' + total.toFixed(0) + ' ms  (' + top.join(' · ') + ')', 'v');
    lines.push('total: ' + total.toFixed(1) + ' ms');
    $('timings').title = 'scan ' + latest.scan_id + '\n' + lines.join('\n');
  }

  // ---------------------------------------------------------------- a new scan

  let loadGen = 0;

  let lastHeartbeat = null;
  function checkScan(s) {
    const id = s.latest ? s.latest.scan_id : null;
    // A head that restarted counts its heartbeat and its scans from the start again.
    const restarted = typeof s.heartbeat === 'number' && lastHeartbeat !== null && s.heartbeat < lastHeartbeat;
    lastHeartbeat = typeof s.heartbeat === 'number' ? s.heartbeat : lastHeartbeat;
    if (id === null || id === undefined) {
      if (sh.loadedScanId !== null) forgetScan();
      return;
    }
    if (id === sh.loadedScanId && !restarted) return;
    loadScan(id);
  }

  // No scan (the head restarted): nothing shown belongs to a scan any more.
  function forgetScan() {
    ++loadGen;
    sh.loadedScanId = null;
    sh.sceneReady = false;
    sh.renderedScanId = null;
    sh.lastResult = null;
    for (const id of ['left-img', 'right-img', 'disp-img']) {
      const img = $(id);
      img.removeAttribute('src');
      img.parentElement.classList.remove('loaded');
      const p = img.parentElement.querySelector('.placeholder');
      if (p) p.textContent = 'no scan yet';
    }
    clearMeasure();
    if (v3.ok) {
      for (const name of ['cloud', 'mesh', 'prims', 'seams']) clearLayer(name);
      cloudData = null;
      v3.bounds = null;
      v3.meshScanId = null;
      $('view3d').classList.remove('ready');
      setText('view3d-msg', 'no scan yet', 'placeholder');
      renderNow();
    }
    setText('scene-info', '', 'muted');
    setText('image-info', '', 'muted');
  }

  function loadScan(id) {
    const gen = ++loadGen;
    sh.loadedScanId = id;
    sh.sceneReady = false;
    loadImages(id);
    loadResult(id, gen);
    loadCloud(id, gen);
    if ($('chk-mesh').checked) loadMesh(id, gen);
    if (sh.clicks.length) measure();
    if (sh.lastCorners) autoCorners();
  }

  // ---------------------------------------------------------------- images and marks

  function imageUrl(name, id) {
    const q = ['scale=' + IMAGE_SCALE];
    if (name !== 'disparity' && !$('chk-overlay').checked) q.push('overlay=0');
    q.push('scan=' + encodeURIComponent(id));
    return '/api/image/' + name + '.jpg?' + q.join('&');
  }

  function loadImages(id) {
    if (id === null || id === undefined) return;
    const pairs = [['left-img', 'left'], ['right-img', 'right'], ['disp-img', 'disparity']];
    for (const [imgId, name] of pairs) {
      const img = $(imgId);
      const url = imageUrl(name, id);
      if (img.getAttribute('src') !== url) img.setAttribute('src', url);
    }
    const [w, h] = imageSize();
    setText('image-info', 'scan ' + id + ', ' + w + '×' + h + ' px shown at 1/' + IMAGE_SCALE, 'muted');
  }

  function setupImage(imgId) {
    const img = $(imgId);
    const box = img.parentElement;
    img.addEventListener('load', () => {
      box.classList.add('loaded');
      drawMarks();
    });
    img.addEventListener('error', () => {
      box.classList.remove('loaded');
      const p = box.querySelector('.placeholder');
      if (p) p.textContent = 'image unavailable';
    });
  }

  const SVGNS = 'http://www.w3.org/2000/svg';
  function svgEl(tag, attrs, text) {
    const e = document.createElementNS(SVGNS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }

  // Marks are drawn in full-resolution pixel coordinates, origin at the top-left pixel's centre.
  function drawMarksOn(svgId, imgId, which) {
    const svg = $(svgId);
    const img = $(imgId);
    const [W, H] = imageSize();
    svg.setAttribute('viewBox', '-0.5 -0.5 ' + W + ' ' + H);
    svg.textContent = '';
    const shownW = img.getBoundingClientRect().width || W / IMAGE_SCALE;
    const k = W / shownW;                 // full px per CSS px
    const r = 7 * k, fs = 13 * k, sw = 2;
    const mark = (u, v, colour, label, shape) => {
      if (!(Number.isFinite(u) && Number.isFinite(v))) return;
      if (shape === 'diamond') {
        const d = r * 1.2;
        svg.appendChild(svgEl('polygon', { points: [u, v - d, u + d, v, u, v + d, u - d, v].join(' '), fill: 'none',
          stroke: colour, 'stroke-width': sw, 'vector-effect': 'non-scaling-stroke' }));
      } else if (shape === 'cross') {
        const d = r * 0.7;
        svg.appendChild(svgEl('path', { d: 'M' + (u - d) + ' ' + v + 'H' + (u + d) + 'M' + u + ' ' + (v - d) + 'V' + (v + d),
          stroke: colour, 'stroke-width': 1.5, 'vector-effect': 'non-scaling-stroke' }));
      } else {
        svg.appendChild(svgEl('circle', { cx: u, cy: v, r, fill: 'none', stroke: colour, 'stroke-width': sw,
          'vector-effect': 'non-scaling-stroke' }));
        svg.appendChild(svgEl('circle', { cx: u, cy: v, r: 1.2 * k, fill: colour }));
      }
      if (label) {
        const t = svgEl('text', { x: u + r * 1.1, y: v - r * 1.1, fill: colour, 'font-size': fs, 'font-family': 'monospace',
          'font-weight': 'bold', 'paint-order': 'stroke', stroke: '#000', 'stroke-width': 3, 'vector-effect': 'non-scaling-stroke' }, label);
        svg.appendChild(t);
      }
    };
    const key = which === 'left' ? 'left_px' : 'right_px';
    const corners = sh.lastCorners && Array.isArray(sh.lastCorners.corners) ? sh.lastCorners.corners : [];
    corners.forEach((c, i) => {
      if (Array.isArray(c[key])) mark(c[key][0], c[key][1], '#40e0ff', 'A' + (i + 1), 'diamond');
    });
    if (which === 'left') sh.clicks.forEach((c) => mark(c[0], c[1], '#c0c0c0', '', 'cross'));
    const pts = sh.lastMeasure && Array.isArray(sh.lastMeasure.points) ? sh.lastMeasure.points : [];
    pts.forEach((p, i) => {
      if (p.ok && Array.isArray(p[key])) mark(p[key][0], p[key][1], '#ff40ff', 'P' + (i + 1));
      else if (!p.ok && which === 'left' && Array.isArray(p.click_px)) mark(p.click_px[0], p.click_px[1], '#ff5252', 'P' + (i + 1) + '?', 'cross');
    });
  }

  function drawMarks() {
    drawMarksOn('left-marks', 'left-img', 'left');
    drawMarksOn('right-marks', 'right-img', 'right');
  }

  // ---------------------------------------------------------------- click-to-measure

  function onLeftClick(e) {
    if (sh.loadedScanId === null) return;
    const img = $('left-img');
    const rect = img.getBoundingClientRect();
    if (!(rect.width > 0 && rect.height > 0)) return;
    const [W, H] = imageSize();
    // CSS position -> full-resolution px (pixel centres at integers): the displayed size may differ from
    // the JPEG's, which is 1/scale of the full image.
    const u = (e.clientX - rect.left) / rect.width * W - 0.5;
    const v = (e.clientY - rect.top) / rect.height * H - 0.5;
    if (sh.clicks.length >= MAX_CLICKS) {
      sh.clicks = [];
      sh.lastMeasure = null;
    }
    sh.clicks.push([Math.round(u * 100) / 100, Math.round(v * 100) / 100]);
    drawMarks();
    measure();
  }

  let measureGen = 0;
  async function measure() {
    const gen = ++measureGen;
    if (!sh.clicks.length) return;
    const clicks = sh.clicks.slice();
    renderMeasurePending(clicks);
    const r = await fetchJson('/api/measure', {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ clicks, search_radius: SEARCH_RADIUS_PX }),
    }, 10000);
    if (gen !== measureGen) return;   // a newer click or a clear came meanwhile
    if (r.ok && r.body && Array.isArray(r.body.points)) {
      sh.lastMeasure = r.body;
      sh.measureError = null;
    } else {
      sh.lastMeasure = null;
      sh.measureError = 'measure: ' + (r.status ? r.status + ' ' : '') + r.error;
    }
    sh.measureSeq++;
    renderMeasure();
    drawMarks();
    buildMeasure3d();
  }

  function renderMeasurePending(clicks) {
    const list = $('measure-list');
    list.textContent = '';
    clicks.forEach((c, i) => list.appendChild(el('div', 'mpoint', 'P' + (i + 1) + '  click (' + fmtVec(c, 1) + ') px … measuring')));
  }

  function renderMeasure() {
    const list = $('measure-list');
    list.textContent = '';
    if (sh.measureError) {
      list.appendChild(el('div', 'mpoint bad err', sh.measureError));
      return;
    }
    const m = sh.lastMeasure;
    if (!m || !m.points.length) {
      list.appendChild(el('div', 'muted', 'no points'));
      return;
    }
    m.points.forEach((p, i) => {
      const row = el('div', 'mpoint' + (p.ok ? '' : ' bad'));
      row.appendChild(el('span', 'idx', 'P' + (i + 1)));
      if (p.ok) {
        row.appendChild(el('span', 'pos', '(' + fmtVec(p.position_mm, 2) + ') mm ± ' + fmt(p.sigma_mm, 2)));
        const extra = [];
        if (Array.isArray(p.left_px)) extra.push('L (' + fmtVec(p.left_px, 1) + ')');
        if (Array.isArray(p.right_px)) extra.push('R (' + fmtVec(p.right_px, 1) + ')');
        if (typeof p.disparity_px === 'number') extra.push('d ' + fmt(p.disparity_px, 2) + ' px');
        if (typeof p.ncc === 'number') extra.push('ncc ' + fmt(p.ncc, 3));
        row.appendChild(el('div', 'muted', extra.join('  ')));
      } else {
        row.appendChild(el('span', 'err', p.error || 'not measured'));
      }
      list.appendChild(row);
    });
    if (m.distance_mm && typeof m.distance_mm.value === 'number') {
      list.appendChild(el('div', 'mresult', 'distance P1–P2: ' + fmt(m.distance_mm.value, 2) + ' ± ' +
        fmt(m.distance_mm.sigma_mm, 2) + ' mm'));
    }
    if (m.plane && Array.isArray(m.plane.normal)) {
      list.appendChild(el('div', 'mresult', 'plane P1 P2 P3: normal (' + fmtVec(m.plane.normal, 4) + '), offset ' +
        fmt(m.plane.offset_mm, 2) + ' mm'));
    } else if (m.plane && m.plane.error) {
      list.appendChild(el('div', 'mpoint err', 'plane: ' + m.plane.error));
    }
    if (m.scan_id !== undefined) list.appendChild(el('div', 'muted', 'scan ' + m.scan_id));
  }

  function clearMeasure() {
    measureGen++;
    sh.clicks = [];
    sh.lastMeasure = null;
    sh.measureError = null;
    sh.lastCorners = null;
    cornersGen++;
    renderMeasure();
    $('corner-list').textContent = '';
    drawMarks();
    buildMeasure3d();
    buildCorners3d();
  }

  let cornersGen = 0;
  async function autoCorners() {
    const gen = ++cornersGen;
    const list = $('corner-list');
    list.textContent = '';
    list.appendChild(el('div', 'muted', 'finding corners …'));
    const r = await fetchJson('/api/corners', {}, 15000);
    if (gen !== cornersGen) return;
    list.textContent = '';
    if (!(r.ok && r.body && Array.isArray(r.body.corners))) {
      sh.lastCorners = null;
      list.appendChild(el('div', 'err', 'auto corners: ' + (r.status ? r.status + ' ' : '') + r.error));
    } else {
      sh.lastCorners = r.body;
      list.appendChild(el('div', 'muted', r.body.corners.length + ' corners proposed (scan ' + r.body.scan_id +
        '); click one to measure it'));
      r.body.corners.forEach((c, i) => {
        const row = el('div', 'corner-item');
        row.appendChild(el('span', 'idx', 'A' + (i + 1)));
        row.appendChild(el('span', '', '(' + fmtVec(c.position_mm, 2) + ') mm ± ' + fmt(c.sigma_mm, 2) +
          (Array.isArray(c.left_px) ? '  L (' + fmtVec(c.left_px, 1) + ')' : '')));
        row.addEventListener('click', () => {
          if (!Array.isArray(c.left_px)) return;
          if (sh.clicks.length >= MAX_CLICKS) sh.clicks = [];
          sh.clicks.push([c.left_px[0], c.left_px[1]]);
          drawMarks();
          measure();
        });
        list.appendChild(row);
      });
    }
    drawMarks();
    buildCorners3d();
  }

  // ---------------------------------------------------------------- result.json

  async function loadResult(id, gen) {
    const r = await fetchJson('/api/result.json', {}, 10000);
    if (gen !== loadGen) return;
    if (!r.ok || !r.body || typeof r.body !== 'object') {
      setText('scene-info', 'result.json: ' + r.error, 'muted');
      return;
    }
    sh.lastResult = r.body;
    buildModel(r.body);
    const res = r.body;
    const prims = Array.isArray(res.primitives) ? res.primitives : [];
    const seams = Array.isArray(res.seams) ? res.seams : [];
    setText('scene-info', 'scan ' + res.scan_id + ': ' + (res.valid_points !== undefined ? res.valid_points + ' points, ' : '') +
      prims.length + ' primitives (' + prims.map((p) => p.type).join(', ') + '), ' + seams.length + ' seams' +
      (seams.length ? ' (' + seams.map((s) => s.type + ' ' + fmt(s.length_mm, 0) + ' mm').join(', ') + ')' : ''), 'muted');
  }

  // ---------------------------------------------------------------- 3-D view

  const v3 = {
    ok: false, renderer: null, scene: null, camera: null, controls: null,
    groups: {}, labels: {}, bounds: null, fitted: false, pending: false,
  };

  function webglAvailable() {
    try {
      const c = document.createElement('canvas');
      return !!(window.WebGLRenderingContext && (c.getContext('webgl') || c.getContext('experimental-webgl')));
    } catch (e) {
      return false;
    }
  }

  function init3d() {
    const box = $('view3d');
    if (typeof THREE === 'undefined' || typeof THREE.OrbitControls === 'undefined') {
      setText('view3d-msg', 'three.js not loaded (/vendor/three/)', 'placeholder');
      sh.webgl = false;
      return;
    }
    if (!webglAvailable()) {
      setText('view3d-msg', 'WebGL is not available in this browser', 'placeholder');
      sh.webgl = false;
      return;
    }
    let renderer;
    try {
      renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    } catch (e) {
      setText('view3d-msg', 'WebGL: ' + e.message, 'placeholder');
      sh.webgl = false;
      return;
    }
    sh.webgl = true;
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.setClearColor(BG, 1);
    box.insertBefore(renderer.domElement, box.firstChild);

    const scene = new THREE.Scene();
    const camera = new THREE.PerspectiveCamera(40, 1, 1, 20000);
    camera.up.set(0, 0, 1);              // robot frame: Z up
    camera.position.set(60, -210, 600);
    scene.add(camera);
    // The mesh's faces shade apart by their orientation: a fixed key light plus a weak headlight.
    scene.add(new THREE.AmbientLight(0xffffff, 0.3));
    const key = new THREE.DirectionalLight(0xffffff, 0.6);
    key.position.set(-0.6, -1, 1.2);
    scene.add(key);
    camera.add(new THREE.PointLight(0xffffff, 0.3));

    const controls = new THREE.OrbitControls(camera, renderer.domElement);
    controls.screenSpacePanning = true;
    controls.target.set(0, 0, -40);
    controls.update();
    controls.addEventListener('change', requestRender);

    Object.assign(v3, { ok: true, renderer, scene, camera, controls });
    for (const g of ['cloud', 'mesh', 'prims', 'seams', 'measure', 'corners', 'axes']) {
      v3.groups[g] = new THREE.Group();
      scene.add(v3.groups[g]);
      v3.labels[g] = [];
    }
    buildAxes();
    onTop(v3.groups.axes);
    applyToggles();

    const resize = () => {
      const w = Math.max(1, box.clientWidth), h = Math.max(1, box.clientHeight);
      renderer.setSize(w, h, false);
      camera.aspect = w / h;
      camera.updateProjectionMatrix();
      renderNow();
    };
    if (window.ResizeObserver) new ResizeObserver(resize).observe(box);
    else window.addEventListener('resize', resize);
    resize();
  }

  // Axes, seams and measurements stay visible through the cloud and the mesh.
  function onTop(group) {
    group.traverse((o) => {
      if (!o.material) return;
      (Array.isArray(o.material) ? o.material : [o.material]).forEach((m) => { m.depthTest = false; m.depthWrite = false; });
      o.renderOrder = 10;
    });
  }

  function requestRender() {
    if (!v3.ok || v3.pending) return;
    v3.pending = true;
    requestAnimationFrame(() => {
      v3.pending = false;
      renderNow();
    });
  }

  function renderNow() {
    if (!v3.ok) return;
    v3.renderer.render(v3.scene, v3.camera);
    updateLabels();
  }

  function disposeGroup(g) {
    if (!g) return;
    g.traverse((o) => {
      const sharedGeometry = o.parent && o.parent.type === 'ArrowHelper';   // r111 shares these
      if (o.geometry && !sharedGeometry) o.geometry.dispose();
      if (o.material) (Array.isArray(o.material) ? o.material : [o.material]).forEach((m) => m.dispose());
    });
    while (g.children.length) g.remove(g.children[0]);
  }

  function clearLayer(name) {
    disposeGroup(v3.groups[name]);
    for (const l of v3.labels[name]) l.el.remove();
    v3.labels[name] = [];
  }

  function addLabel(layer, pos, text, cls, colour) {
    const e = el('div', 'lbl' + (cls ? ' ' + cls : ''), text);
    if (colour !== undefined) e.style.color = '#' + new THREE.Color(colour).getHexString();
    $('labels3d').appendChild(e);
    v3.labels[layer].push({ el: e, pos: pos.clone() });
  }

  const _p = () => new THREE.Vector3();
  function updateLabels() {
    if (!v3.ok) return;
    const box = $('view3d');
    const w = box.clientWidth, h = box.clientHeight;
    const q = _p();
    for (const name in v3.labels) {
      const visible = v3.groups[name].visible;
      for (const l of v3.labels[name]) {
        q.copy(l.pos).project(v3.camera);
        const inside = visible && q.z > -1 && q.z < 1 && Math.abs(q.x) <= 1.05 && Math.abs(q.y) <= 1.05;
        l.el.style.display = inside ? '' : 'none';
        if (inside) {
          l.el.style.left = ((q.x + 1) / 2 * w).toFixed(1) + 'px';
          l.el.style.top = ((1 - q.y) / 2 * h).toFixed(1) + 'px';
        }
      }
    }
  }

  function vec(a) {
    return Array.isArray(a) && a.length >= 3 && a.every((x) => typeof x === 'number' && Number.isFinite(x))
      ? new THREE.Vector3(a[0], a[1], a[2]) : null;
  }

  function buildAxes() {
    const g = v3.groups.axes;
    const L = 100;
    const axes = [[new THREE.Vector3(1, 0, 0), 0xff4040, 'X'], [new THREE.Vector3(0, 1, 0), 0x40e040, 'Y'],
      [new THREE.Vector3(0, 0, 1), 0x4080ff, 'Z']];
    for (const [d, c, name] of axes) {
      g.add(new THREE.ArrowHelper(d, new THREE.Vector3(0, 0, 0), L, c, 12, 6));
      addLabel('axes', d.clone().multiplyScalar(L + 12), name, 'axis', c);
    }
  }

  // Colours: gray from the scan, or height (z) over the 2nd..98th percentile, blue low to red high.
  function jet(t) {
    t = Math.min(1, Math.max(0, t));
    const r = Math.min(1, Math.max(0, 1.5 - Math.abs(4 * t - 3)));
    const g = Math.min(1, Math.max(0, 1.5 - Math.abs(4 * t - 2)));
    const b = Math.min(1, Math.max(0, 1.5 - Math.abs(4 * t - 1)));
    return [r, g, b];
  }

  let cloudData = null;   // {xyz, gray, n}

  function colourCloud() {
    if (!cloudData || !v3.groups.cloud.children.length) return;
    const { xyz, gray, n } = cloudData;
    const rgb = new Uint8Array(3 * n);
    if ($('sel-colour').value === 'height') {
      const zs = [];
      const stride = Math.max(1, Math.floor(n / 20000));
      for (let i = 0; i < n; i += stride) if (Number.isFinite(xyz[3 * i + 2])) zs.push(xyz[3 * i + 2]);
      zs.sort((a, b) => a - b);
      const lo = zs.length ? zs[Math.floor(0.02 * (zs.length - 1))] : 0;
      const hi = zs.length ? zs[Math.floor(0.98 * (zs.length - 1))] : 1;
      const span = hi - lo > 1e-6 ? hi - lo : 1;
      for (let i = 0; i < n; ++i) {
        const c = jet((xyz[3 * i + 2] - lo) / span);
        rgb[3 * i] = 255 * c[0]; rgb[3 * i + 1] = 255 * c[1]; rgb[3 * i + 2] = 255 * c[2];
      }
      cloudData.heightRange = [lo, hi];
      setText('colour-info', 'z ' + lo.toFixed(0) + ' (blue) … ' + hi.toFixed(0) + ' mm (red)', 'muted');
    } else {
      setText('colour-info', '', 'muted');
      for (let i = 0; i < n; ++i) {
        const g = 24 + gray[i] * (231 / 255);    // lifted off the background
        rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = g;
      }
    }
    const pts = v3.groups.cloud.children[0];
    const old = pts.geometry.getAttribute('color');
    if (old && old.array.length === rgb.length) {   // reuse the GPU buffer
      old.array.set(rgb);
      old.needsUpdate = true;
    } else {
      pts.geometry.setAttribute('color', new THREE.BufferAttribute(rgb, 3, true));
    }
  }

  function parseCloud(buf) {
    if (buf.byteLength < 8) throw new Error('cloud.bin: ' + buf.byteLength + ' bytes');
    const dv = new DataView(buf);
    const magic = String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3));
    if (magic !== 'SHC1') throw new Error('cloud.bin: magic "' + magic + '", not SHC1');
    const n = dv.getUint32(4, true);
    if (buf.byteLength < 8 + 13 * n) throw new Error('cloud.bin: ' + buf.byteLength + ' bytes for ' + n + ' points');
    return { n, xyz: new Float32Array(buf, 8, 3 * n), gray: new Uint8Array(buf, 8 + 12 * n, n) };
  }

  function parseMesh(buf) {
    if (buf.byteLength < 12) throw new Error('mesh.bin: ' + buf.byteLength + ' bytes');
    const dv = new DataView(buf);
    const magic = String.fromCharCode(dv.getUint8(0), dv.getUint8(1), dv.getUint8(2), dv.getUint8(3));
    if (magic !== 'SHM1') throw new Error('mesh.bin: magic "' + magic + '", not SHM1');
    const nv = dv.getUint32(4, true), nf = dv.getUint32(8, true);
    if (buf.byteLength < 12 + 12 * nv + 12 * nf) throw new Error('mesh.bin: ' + buf.byteLength + ' bytes for ' + nv + ' vertices, ' + nf + ' faces');
    const index = new Uint32Array(buf, 12 + 12 * nv, 3 * nf);
    for (let i = 0; i < index.length; ++i) if (index[i] >= nv) throw new Error('mesh.bin: index ' + index[i] + ' >= ' + nv);
    return { nv, nf, xyz: new Float32Array(buf, 12, 3 * nv), index };
  }

  // The cloud comes in grid order: the median distance of consecutive points is the grid's spacing.
  function pointSpacing(c) {
    const d = [];
    const stride = Math.max(1, Math.floor(c.n / 4000));
    for (let i = 0; i + 1 < c.n; i += stride) {
      const dx = c.xyz[3 * i + 3] - c.xyz[3 * i], dy = c.xyz[3 * i + 4] - c.xyz[3 * i + 1], dz = c.xyz[3 * i + 5] - c.xyz[3 * i + 2];
      const l = Math.sqrt(dx * dx + dy * dy + dz * dz);
      if (Number.isFinite(l) && l > 0) d.push(l);
    }
    if (!d.length) return 1.5;
    d.sort((a, b) => a - b);
    return Math.min(10, Math.max(0.2, d[Math.floor(d.length / 2)]));
  }

  function boundsOf(xyz, n) {
    const min = [Infinity, Infinity, Infinity], max = [-Infinity, -Infinity, -Infinity];
    for (let i = 0; i < n; ++i) {
      const x = xyz[3 * i], y = xyz[3 * i + 1], z = xyz[3 * i + 2];
      if (!(Number.isFinite(x) && Number.isFinite(y) && Number.isFinite(z))) continue;
      if (x < min[0]) min[0] = x; if (x > max[0]) max[0] = x;
      if (y < min[1]) min[1] = y; if (y > max[1]) max[1] = y;
      if (z < min[2]) min[2] = z; if (z > max[2]) max[2] = z;
    }
    if (!(min[0] <= max[0])) return null;
    return new THREE.Box3(new THREE.Vector3(min[0], min[1], min[2]), new THREE.Vector3(max[0], max[1], max[2]));
  }

  async function loadCloud(id, gen) {
    if (!v3.ok) return;
    const r = await fetchBin('/api/cloud.bin?scan=' + encodeURIComponent(id));
    if (gen !== loadGen) return;
    if (!r.ok) {
      setText('view3d-msg', 'cloud: ' + (r.status ? r.status + ' ' : '') + r.error, 'placeholder');
      return;
    }
    let c;
    try {
      c = parseCloud(r.buf);
    } catch (e) {
      setText('view3d-msg', e.message, 'placeholder');
      return;
    }
    clearLayer('cloud');
    cloudData = c;
    const geom = new THREE.BufferGeometry();
    geom.setAttribute('position', new THREE.BufferAttribute(c.xyz, 3));
    // Points as wide as the decimated grid's spacing (in mm, so that zooming in leaves no holes).
    const mat = new THREE.PointsMaterial({ size: 1.3 * pointSpacing(c), sizeAttenuation: true, vertexColors: THREE.VertexColors });
    const pts = new THREE.Points(geom, mat);
    pts.frustumCulled = false;
    v3.groups.cloud.add(pts);
    colourCloud();
    v3.bounds = boundsOf(c.xyz, c.n);
    sh.cloudPoints = c.n;
    $('view3d').classList.add('ready');
    if (!v3.fitted && v3.bounds) {
      fitView();
      v3.fitted = true;
    }
    renderNow();
    sh.renderedScanId = r.scanId !== null ? r.scanId : id;
    sh.sceneReady = true;
  }

  async function loadMesh(id, gen) {
    if (!v3.ok) return;
    const r = await fetchBin('/api/mesh.bin?scan=' + encodeURIComponent(id));
    if (gen !== loadGen) return;
    clearLayer('mesh');
    if (!r.ok) {
      setText('scene-info', 'mesh: ' + (r.status ? r.status + ' ' : '') + r.error, 'muted');
      requestRender();
      return;
    }
    let m;
    try {
      m = parseMesh(r.buf);
    } catch (e) {
      setText('scene-info', e.message, 'muted');
      return;
    }
    v3.meshScanId = id;
    const geom = new THREE.BufferGeometry();
    geom.setAttribute('position', new THREE.BufferAttribute(m.xyz, 3));
    geom.setIndex(new THREE.BufferAttribute(m.index, 1));
    geom.computeVertexNormals();
    const mesh = new THREE.Mesh(geom, new THREE.MeshLambertMaterial({ color: 0x8fa3b8, side: THREE.DoubleSide }));
    mesh.frustumCulled = false;
    v3.groups.mesh.add(mesh);
    requestRender();
  }

  function lineFrom(points, colour, closed) {
    const geom = new THREE.BufferGeometry().setFromPoints(points);
    const mat = new THREE.LineBasicMaterial({ color: colour });
    return closed ? new THREE.LineLoop(geom, mat) : new THREE.Line(geom, mat);
  }

  function buildModel(res) {
    if (!v3.ok) return;
    clearLayer('prims');
    clearLayer('seams');
    const prims = Array.isArray(res.primitives) ? res.primitives : [];
    prims.forEach((p, i) => {
      const colour = PRIM_COLOURS[i % PRIM_COLOURS.length];
      try {
        if (p.type === 'plane') buildPlane(p, i, colour);
        else if (p.type === 'cylinder') buildCylinder(p, i, colour);
        else buildQuadric(p, i, colour);
      } catch (e) {
        /* a malformed primitive is left out, the others are drawn */
      }
    });
    const seams = Array.isArray(res.seams) ? res.seams : [];
    seams.forEach((s, i) => { try { buildSeam(s, i); } catch (e) { /* left out */ } });
    onTop(v3.groups.seams);
    requestRender();
  }

  function buildPlane(p, i, colour) {
    const g = v3.groups.prims;
    const corners = Array.isArray(p.corners_mm) ? p.corners_mm.map(vec).filter(Boolean) : [];
    const centre = vec(p.point_mm);
    if (corners.length >= 3) g.add(lineFrom(corners, colour, true));
    const n = vec(p.normal);
    if (centre && n && n.lengthSq() > 0) {
      const ext = Array.isArray(p.extent_mm) ? Math.min(p.extent_mm[0], p.extent_mm[1]) : 60;
      g.add(new THREE.ArrowHelper(n.clone().normalize(), centre, Math.max(10, Math.min(40, 0.3 * ext)), colour, 6, 3));
    }
    const ext = Array.isArray(p.extent_mm) ? fmt(p.extent_mm[0], 1) + ' × ' + fmt(p.extent_mm[1], 1) + ' mm' : '';
    // At the middle of an edge of the outline: labels at the centroids would hide the faces they name.
    const at = corners.length >= 2 ? corners[0].clone().add(corners[1]).multiplyScalar(0.5) : centre;
    if (at) addLabel('prims', at, 'plane ' + i + ': ' + ext, '', colour);
  }

  function buildCylinder(p, i, colour) {
    const g = v3.groups.prims;
    const axis = vec(p.axis_dir), at = vec(p.axis_point_mm);
    const r = p.radius_mm, len = p.length_mm;
    if (!axis || !at || !(r > 0) || !(len > 0)) return;
    axis.normalize();
    const cyl = new THREE.CylinderBufferGeometry(r, r, len, 24, 1, true);
    const edges = new THREE.EdgesGeometry(cyl, 1);
    cyl.dispose();
    const wire = new THREE.LineSegments(edges, new THREE.LineBasicMaterial({ color: colour, transparent: true, opacity: 0.8 }));
    wire.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), axis);
    wire.position.copy(at);
    g.add(wire);
    const half = axis.clone().multiplyScalar(len / 2);
    g.add(lineFrom([at.clone().sub(half), at.clone().add(half)], colour, false));
    addLabel('prims', at, 'cylinder ' + i + ': r ' + fmt(r, 1) + ' mm, L ' + fmt(len, 1) + ' mm', '', colour);
  }

  // A quadric carries only its coefficients: the label goes to its centre where that exists and lies
  // near the cloud, else beside the cloud's centre.
  function buildQuadric(p, i, colour) {
    const q = p.coefficients;
    let at = null;
    if (Array.isArray(q) && q.length === 10) {
      const A = new THREE.Matrix3().set(q[0], q[3] / 2, q[4] / 2, q[3] / 2, q[1], q[5] / 2, q[4] / 2, q[5] / 2, q[2]);
      if (Math.abs(A.determinant()) > 1e-12) {
        const inv = new THREE.Matrix3().getInverse(A);
        const c = new THREE.Vector3(q[6], q[7], q[8]).applyMatrix3(inv).multiplyScalar(-0.5);
        if (v3.bounds && v3.bounds.clone().expandByScalar(100).containsPoint(c)) at = c;
      }
    }
    if (!at && v3.bounds) at = v3.bounds.getCenter(new THREE.Vector3()).add(new THREE.Vector3(0, 0, 10 + 8 * i));
    if (!at) at = new THREE.Vector3(0, 0, 0);
    addLabel('prims', at, 'quadric ' + i + ' (region ' + p.region + ', ' + (p.points || '?') + ' px' +
      (typeof p.rms_mm === 'number' ? ', rms ' + fmt(p.rms_mm, 2) + ' mm' : '') + ')', '', colour);
  }

  function buildSeam(s, i) {
    const g = v3.groups.seams;
    const pts = Array.isArray(s.points) ? s.points : [];
    const colour = SEAM_COLOURS[s.type] !== undefined ? SEAM_COLOURS[s.type] : 0xffffff;
    const pos = pts.map((p) => vec(p.position_mm)).filter(Boolean);
    if (pos.length >= 2) g.add(lineFrom(pos, colour, false));
    // Tangent (along the path) and the torch-side normal (mean of normal_a and normal_b) every ~10 mm.
    const every = Math.max(1, Math.round(pts.length / Math.max(2, Math.round((s.length_mm || pts.length) / 10))));
    for (let k = 0; k < pts.length; k += every) {
      const p = pts[k];
      const o = vec(p.position_mm);
      if (!o) continue;
      const t = vec(p.tangent);
      if (t && t.lengthSq() > 1e-12) g.add(new THREE.ArrowHelper(t.normalize(), o, 8, 0xffe040, 3, 1.6));
      const na = vec(p.normal_a), nb = vec(p.normal_b);
      let n = vec(p.normal);
      if (!n && (na || nb)) n = (na || new THREE.Vector3()).clone().add(nb || new THREE.Vector3());
      if (n && n.lengthSq() > 1e-12) g.add(new THREE.ArrowHelper(n.normalize(), o, 10, 0xff60ff, 3, 1.6));
    }
    if (pos.length) {
      addLabel('seams', pos[pos.length - 1], 'seam ' + i + ' ' + s.type + ' ' + fmt(s.length_mm, 0) + ' mm',
        'seam', colour);
    }
  }

  function buildMeasure3d() {
    if (!v3.ok) return;
    clearLayer('measure');
    const m = sh.lastMeasure;
    if (!m || !Array.isArray(m.points)) { requestRender(); return; }
    const g = v3.groups.measure;
    const good = [];
    m.points.forEach((p, i) => {
      const c = p.ok ? vec(p.position_mm) : null;
      if (!c) return;
      const s = new THREE.Mesh(new THREE.SphereBufferGeometry(2.5, 16, 12), new THREE.MeshBasicMaterial({ color: MEASURE_COLOUR }));
      s.position.copy(c);
      g.add(s);
      good.push(c);
      addLabel('measure', c, 'P' + (i + 1), 'measure');
    });
    if (good.length >= 2 && m.distance_mm && typeof m.distance_mm.value === 'number') {
      g.add(lineFrom([good[0], good[1]], MEASURE_COLOUR, false));
      addLabel('measure', good[0].clone().add(good[1]).multiplyScalar(0.5), fmt(m.distance_mm.value, 2) + ' mm', 'measure');
    }
    if (good.length >= 3) g.add(lineFrom(good.slice(0, 3), MEASURE_COLOUR, true));
    onTop(g);
    requestRender();
  }

  function buildCorners3d() {
    if (!v3.ok) return;
    clearLayer('corners');
    const cs = sh.lastCorners && Array.isArray(sh.lastCorners.corners) ? sh.lastCorners.corners : [];
    const g = v3.groups.corners;
    cs.forEach((c, i) => {
      const p = vec(c.position_mm);
      if (!p) return;
      const s = new THREE.Mesh(new THREE.SphereBufferGeometry(1.8, 12, 8), new THREE.MeshBasicMaterial({ color: CORNER_COLOUR }));
      s.position.copy(p);
      g.add(s);
      addLabel('corners', p, 'A' + (i + 1), '', CORNER_COLOUR);
    });
    onTop(g);
    requestRender();
  }

  function project3d(x, y, z) {
    if (!v3.ok) return null;
    v3.camera.updateMatrixWorld();
    const q = new THREE.Vector3(x, y, z).project(v3.camera);
    if (!(q.z > -1 && q.z < 1)) return null;
    const box = $('view3d');
    return [(q.x + 1) / 2 * box.clientWidth, (1 - q.y) / 2 * box.clientHeight];
  }

  function fitView() {
    if (!v3.ok) return;
    let b = v3.bounds;
    if (!b) {
      b = new THREE.Box3();
      for (const name of ['prims', 'seams', 'measure']) b.expandByObject(v3.groups[name]);
      if (b.isEmpty()) b = new THREE.Box3(new THREE.Vector3(-100, -100, -100), new THREE.Vector3(100, 100, 100));
    }
    const centre = b.getCenter(new THREE.Vector3());
    const radius = Math.max(10, 0.9 * b.getSize(new THREE.Vector3()).length() / 2);
    const cam = v3.camera;
    let dir = cam.position.clone().sub(v3.controls.target);
    if (dir.lengthSq() < 1e-9) dir.set(0.1, -0.35, 1);
    dir.normalize();
    const vfov = cam.fov * Math.PI / 180;
    const hfov = 2 * Math.atan(Math.tan(vfov / 2) * cam.aspect);
    const dist = radius / Math.sin(Math.min(vfov, hfov) / 2) * 1.02;
    cam.position.copy(centre).add(dir.multiplyScalar(dist));
    cam.near = Math.max(0.5, dist / 100);
    cam.far = dist * 20;
    cam.updateProjectionMatrix();
    v3.controls.target.copy(centre);
    v3.controls.update();
    renderNow();
  }

  function applyToggles() {
    if (!v3.ok) return;
    v3.groups.mesh.visible = $('chk-mesh').checked;
    v3.groups.prims.visible = $('chk-prims').checked;
    v3.groups.seams.visible = $('chk-seams').checked;
    $('labels3d').classList.toggle('hidden', !$('chk-labels').checked);
    requestRender();
  }

  // ---------------------------------------------------------------- commands

  async function command(body) {
    const token = $('token').value.trim();
    const headers = { 'Content-Type': 'application/json' };
    if (token) headers['X-Seamhead-Token'] = token;
    const name = body.command;
    showMessage(name + ': sending …', 'info');
    const r = await fetchJson('/api/command', { method: 'POST', headers, body: JSON.stringify(body) }, 5000);
    sh.lastCommand = { request: body, status: r.status, body: r.body };
    const b = r.body && typeof r.body === 'object' ? r.body : {};
    if (r.status === 200 && b.accepted !== false) {
      showMessage(name + ': accepted' + (b.seq !== undefined ? ' (seq ' + b.seq + ')' : ''), 'ok');
    } else if (r.status === 409 || b.accepted === false) {
      showMessage(name + ': refused (' + r.status + '): ' + (b.reason || r.error) +
        (b.reason_code !== undefined ? ' (reason ' + b.reason_code + ')' : ''), 'err');
    } else if (r.status === 401) {
      showMessage(name + ': refused (401): ' + r.error + (token ? '' : ' — enter the token'), 'err');
    } else if (r.status === 403) {
      showMessage(name + ': refused (403): ' + r.error, 'err');
    } else if (r.status === 0) {
      showMessage(name + ': ' + r.error, 'err');
    } else {
      showMessage(name + ': error (' + r.status + '): ' + r.error, 'err');
    }
  }

  function jobCommand() {
    const id = Number($('job-id').value);
    if (!Number.isInteger(id) || id < 0) {
      showMessage('job: the job id must be a whole number', 'err');
      return;
    }
    const body = { command: 'job', job_id: id };
    const nearS = $('job-near').value.trim(), farS = $('job-far').value.trim();
    if (nearS !== '' || farS !== '') {
      const near = Number(nearS || 0), far = Number(farS || 0);
      if (!(near >= 0 && far >= 0)) {
        showMessage('job: near and far must be ≥ 0 mm (0: the job\'s)', 'err');
        return;
      }
      body.near_mm = near;
      body.far_mm = far;
    }
    command(body);
  }

  // ---------------------------------------------------------------- start

  function start() {
    const tok = $('token');
    try { tok.value = sessionStorage.getItem(TOKEN_KEY) || ''; } catch (e) { /* storage off */ }
    tok.addEventListener('input', () => {
      try { sessionStorage.setItem(TOKEN_KEY, tok.value); } catch (e) { /* storage off */ }
    });
    $('btn-trigger').addEventListener('click', () => command({ command: 'trigger' }));
    $('btn-abort').addEventListener('click', () => command({ command: 'abort' }));
    $('btn-ack').addEventListener('click', () => command({ command: 'ack' }));
    $('btn-job').addEventListener('click', jobCommand);
    $('btn-auto').addEventListener('click', () => {
      if (sh.loadedScanId === null) { $('corner-list').textContent = 'no scan yet'; return; }
      autoCorners();
    });
    $('btn-clear').addEventListener('click', clearMeasure);
    $('btn-fit').addEventListener('click', fitView);
    $('left-img').addEventListener('click', onLeftClick);
    for (const id of ['left-img', 'right-img', 'disp-img']) setupImage(id);
    $('chk-overlay').addEventListener('change', () => { if (sh.loadedScanId !== null) loadImages(sh.loadedScanId); });
    $('chk-mesh').addEventListener('change', () => {
      applyToggles();
      if ($('chk-mesh').checked && sh.loadedScanId !== null && v3.meshScanId !== sh.loadedScanId) loadMesh(sh.loadedScanId, loadGen);
    });
    for (const id of ['chk-prims', 'chk-seams', 'chk-labels']) $(id).addEventListener('change', applyToggles);
    $('sel-colour').addEventListener('change', () => { colourCloud(); requestRender(); });
    window.addEventListener('resize', drawMarks);
    init3d();
    poll();
  }

  if (document.readyState === 'loading') document.addEventListener('DOMContentLoaded', start);
  else start();
})();
