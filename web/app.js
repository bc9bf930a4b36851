// knitd's storefront page: submit a mesh, follow the job live, show its
// previews and hand over the knitout. Talks to the HTTP/JSON front of the
// knitd that serves it (server/http_front.hpp): every /v1 call carries
// "authorization: Bearer KEY". Progress comes from GET /v1/jobs/{id}/events
// (Server-Sent Events) read with fetch() streaming, since EventSource cannot
// send the authorization header; artifacts are fetched the same way and
// shown through blob: URLs.
//
// window.knitdPage exposes the page's state to tests (tests/browser/).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';

const $ = (id) => document.getElementById(id);
const page = {
  state: 'idle',  // idle, submitting, then the job's states (received ... ready, failed, cancelled)
  job: null,
  previews: {},   // name -> {width, height} once decoded
  yarn: null,     // {yarns, points} once drawn
  errors: [],
  progressEvents: 0,  // progress events shown for the current job
  machines: null,     // profile names from GET /v1/machines once read
};
window.knitdPage = page;

let run = null;   // the current job's AbortController
const urls = [];  // blob: URLs of the current job, revoked when a new order starts

function setState(s) {
  page.state = s;
  document.body.dataset.state = s;
  $('job-state').textContent = s;
  $('job-state').className = `state state-${s}`;
}

function showError(msg) {
  page.errors.push(msg);
  $('error').textContent = msg;
  $('error').hidden = false;
}

function logEvent(text) {
  const li = document.createElement('li');
  li.textContent = text;
  const list = $('events');
  list.append(li);
  while (list.children.length > 200) list.firstChild.remove();
}

function apiKey() {
  return $('api-key').value.trim();
}

// fetch() against the API with the key; errors carry the server's message.
async function api(path, options = {}) {
  const headers = { ...(options.headers || {}), authorization: `Bearer ${apiKey()}` };
  const res = await fetch(path, { ...options, headers });
  if (!res.ok) {
    let msg = `HTTP ${res.status}`;
    try {
      const j = await res.json();
      if (j.error) msg = `${j.error.code}: ${j.error.message}`;
    } catch { /* not JSON */ }
    throw new Error(msg);
  }
  return res;
}

function randomKey() {
  if (crypto.randomUUID) return crypto.randomUUID();  // secure contexts only
  return Array.from(crypto.getRandomValues(new Uint8Array(16)), (b) => b.toString(16).padStart(2, '0')).join('');
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// --- submitting ---------------------------------------------------------------

async function submit(ev) {
  ev.preventDefault();
  const file = $('mesh').files[0];
  if (!file) return;
  if (run) run.abort();
  run = new AbortController();
  resetJob();
  sessionStorage.setItem('knitd-key', apiKey());
  $('status').hidden = false;
  $('submit').disabled = true;
  setState('submitting');
  const params = {
    size_mm: Number($('size').value),
    stitch_width: Number($('stitch-width').value),
    stitch_height: Number($('stitch-height').value),
  };
  // Plain is the default; left out, the order's parameters stay as before.
  if ($('decrease').value !== 'plain') params.decrease = $('decrease').value;
  if ($('end').value !== 'waste') params.end = $('end').value;
  if ($('rows').value !== 'distance') params.rows = $('rows').value;
  const q = new URLSearchParams({
    file_name: file.name,
    params: JSON.stringify(params),
    machine: $('machine').value,
    idempotency_key: randomKey(),
  });
  try {
    const res = await api(`/v1/jobs?${q}`, {
      method: 'POST',
      body: file,
      headers: { 'content-type': 'application/octet-stream' },
      signal: run.signal,
    });
    const job = await res.json();
    page.job = job;
    $('job-id').textContent = `#${job.id}`;
    setState(job.state);
    logEvent(`submitted ${file.name} (${file.size} bytes): job ${job.id}${job.created ? '' : ' (already submitted)'}`);
    await follow(job.id, run.signal);
  } catch (e) {
    if (!run.signal.aborted) {
      setState('error');
      showError(`Could not submit: ${e.message}`);
    }
  } finally {
    $('submit').disabled = false;
  }
}

function resetJob() {
  for (const u of urls.splice(0)) URL.revokeObjectURL(u);
  page.job = null;
  page.previews = {};
  page.yarn = null;
  page.errors = [];
  page.progressEvents = 0;
  $('events').replaceChildren();
  $('summary').replaceChildren();
  $('summary').hidden = true;
  $('error').hidden = true;
  $('downloads').hidden = true;
  $('previews').hidden = true;
  $('progress').value = 0;
  $('progress-text').textContent = '';
  task = 'design';
  $('pattern-img').removeAttribute('src');
  $('timeline-img').removeAttribute('src');
  $('timeline-figure').hidden = true;
  disposeYarn();
}

// --- following the job (SSE over fetch) ------------------------------------------

function parseSse(block) {
  const ev = { event: 'message', data: '', id: null };
  for (const line of block.split('\n')) {
    if (line.startsWith(':')) continue;  // keep-alive comment
    const colon = line.indexOf(':');
    const field = colon < 0 ? line : line.slice(0, colon);
    const value = colon < 0 ? '' : line.slice(colon + 1).replace(/^ /, '');
    if (field === 'event') ev.event = value;
    else if (field === 'data') ev.data += (ev.data ? '\n' : '') + value;
    else if (field === 'id') ev.id = value;
  }
  return ev;
}

// Reads the event stream until the job is ready, failed or cancelled;
// reconnects from the last event seen if the connection drops.
async function follow(jobId, signal) {
  let after = 0;
  let failures = 0;
  while (!signal.aborted) {
    try {
      const res = await api(`/v1/jobs/${jobId}/events?after=${after}`, {
        headers: { accept: 'text/event-stream' },
        signal,
      });
      const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
      let buf = '';
      for (;;) {
        const { value, done } = await reader.read();
        if (done) break;
        buf += value.replace(/\r\n/g, '\n');
        let cut;
        while ((cut = buf.indexOf('\n\n')) >= 0) {
          const ev = parseSse(buf.slice(0, cut));
          buf = buf.slice(cut + 2);
          if (ev.id) after = Number(ev.id);
          failures = 0;
          if (await onEvent(jobId, ev)) {
            reader.cancel().catch(() => {});
            return;
          }
        }
      }
    } catch (e) {
      if (signal.aborted) return;
      if (++failures > 20) {
        showError(`Lost the progress stream: ${e.message}`);
        return;
      }
      logEvent(`progress stream interrupted (${e.message}); reconnecting`);
    }
    await sleep(1000);
  }
}

const DESIGN_SHARE = 0.7;
let task = 'design';  // the task the progress events are about (from "task" events)

// Handles one event; true when the job needs no more following.
async function onEvent(jobId, ev) {
  if (ev.event === 'end') {
    // The job reached a final state: show where it stands.
    const job = await (await api(`/v1/jobs/${jobId}`)).json();
    await onState(jobId, job.state, job.error);
    return true;
  }
  let e;
  try {
    e = JSON.parse(ev.data);
  } catch {
    return false;
  }
  if (e.kind === 'task' && e.stage) task = e.stage;
  if (e.kind === 'progress') {
    page.progressEvents += 1;
    // One bar for the job: the design is most of the work, the compile the rest.
    const f = Math.max(0, Math.min(1, e.fraction ?? 0));
    const [from, span] = task === 'compile' ? [DESIGN_SHARE, 1 - DESIGN_SHARE] : [0, DESIGN_SHARE];
    $('progress').value = from + span * f;
    const what = [task, e.stage].filter((x, i, a) => x && a.indexOf(x) === i).join(' · ');
    $('progress-text').textContent = `${what} ${Math.round(100 * f)}% ${e.message || ''}`.trim();
    return false;
  }
  logEvent(`${e.kind}${e.state ? ` → ${e.state}` : ''}${e.message ? `: ${e.message}` : ''}`);
  if (e.kind === 'state') return onState(jobId, e.state, e.message);
  return false;
}

async function onState(jobId, state, message) {
  setState(state);
  if (state === 'designed' || state === 'compiling') {
    $('progress').value = Math.max($('progress').value, DESIGN_SHARE);
    await loadDesignPreviews(jobId);
    return false;
  }
  if (['ready', 'claimed', 'fabricating', 'done'].includes(state)) {
    $('progress').value = 1;
    $('progress-text').textContent = 'done';
    await loadDesignPreviews(jobId);
    await loadProgramArtifacts(jobId);
    return true;
  }
  if (state === 'failed' || state === 'cancelled') {
    let why = message;
    try {
      const job = await (await api(`/v1/jobs/${jobId}`)).json();
      why = job.error || message;
    } catch { /* keep the event's message */ }
    $('progress-text').textContent = `stopped at: ${$('progress-text').textContent || state}`;
    showError(`The job ${state}${why ? `: ${why}` : ''}`);
    return true;
  }
  return false;
}

// --- artifacts and previews --------------------------------------------------------

async function artifact(jobId, name) {
  const res = await api(`/v1/jobs/${jobId}/artifacts/${encodeURIComponent(name)}`);
  return res.arrayBuffer();
}

function blobUrl(bytes, type) {
  const u = URL.createObjectURL(new Blob([bytes], { type }));
  urls.push(u);
  return u;
}

async function showImage(jobId, name, type, img) {
  try {
    img.src = blobUrl(await artifact(jobId, name), type);
    await img.decode();
    page.previews[name] = { width: img.naturalWidth, height: img.naturalHeight };
  } catch (e) {
    page.errors.push(`${name}: ${e.message}`);
    img.alt = `${name}: not available (${e.message})`;
  }
}

let designLoaded = null;
function loadDesignPreviews(jobId) {
  if (designLoaded && designLoaded.job === jobId) return designLoaded.promise;
  $('previews').hidden = false;
  const promise = Promise.all([
    showImage(jobId, 'pattern.png', 'image/png', $('pattern-img')),
    artifact(jobId, 'yarn.glb').then(showYarn).catch((e) => {
      page.errors.push(`yarn.glb: ${e.message}`);
      $('yarn-note').textContent = `No 3D yarn: ${e.message}`;
    }),
  ]);
  designLoaded = { job: jobId, promise };
  return promise;
}

async function loadProgramArtifacts(jobId) {
  const link = async (name, type, a) => {
    try {
      a.href = blobUrl(await artifact(jobId, name), type);
      a.hidden = false;
    } catch (e) {
      a.hidden = true;
      page.errors.push(`${name}: ${e.message}`);
    }
  };
  await Promise.all([
    showImage(jobId, 'timeline.svg', 'image/svg+xml', $('timeline-img')).then(() => {
      $('timeline-figure').hidden = !page.previews['timeline.svg'];
    }),
    link('program.k', 'text/plain', $('download-program')),
    link('report.json', 'application/json', $('download-report')),
    artifact(jobId, 'report.json').then(showSummary).catch(() => {}),
  ]);
  $('downloads').hidden = $('download-program').hidden;
}

// The compile report (pipeline::program_report_json) in a few words.
function showSummary(bytes) {
  const r = JSON.parse(new TextDecoder().decode(bytes));
  const rows = [
    ['machine', r.machine],
    ['yarn', `${(r.yarn_mm / 1000).toFixed(2)} m`],
    ['machine time', `${Math.round(r.machine_seconds / 60)} min`],
    ['needles', Array.isArray(r.needles) ? `${r.needles[1] - r.needles[0] + 1} (${r.needles[0]}…${r.needles[1]})` : ''],
    ['courses', r.courses],
    ['carriage passes', r.passes],
    ['transfers', r.transfers],
    ['racks', r.racks],
  ];
  const dl = $('summary');
  dl.replaceChildren();
  for (const [k, v] of rows) {
    if (v === undefined || v === '' || Number.isNaN(v)) continue;
    const dt = document.createElement('dt');
    dt.textContent = k;
    const dd = document.createElement('dd');
    dd.textContent = String(v);
    dl.append(dt, dd);
  }
  dl.hidden = false;
}

// --- the 3D yarn ---------------------------------------------------------------------

let viewer = null;

function disposeYarn() {
  if (!viewer) return;
  viewer.observer.disconnect();
  viewer.controls.dispose();
  viewer.renderer.dispose();
  viewer.renderer.domElement.remove();
  viewer = null;
  $('yarn-note').hidden = false;
  $('yarn-note').textContent = 'The yarn appears after the design.';
}

async function showYarn(bytes) {
  const box = $('yarn-view');
  disposeYarn();
  let renderer;
  try {
    // preserveDrawingBuffer keeps the last frame readable (screenshots, tests).
    renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  } catch (e) {
    throw new Error(`WebGL is not available in this browser (${e.message})`);
  }
  const gltf = await new Promise((resolve, reject) => new GLTFLoader().parse(bytes, '', resolve, reject));
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setClearColor(0x24232b, 1);
  renderer.domElement.id = 'yarn-canvas';
  $('yarn-note').hidden = true;
  box.append(renderer.domElement);

  const scene = new THREE.Scene();
  scene.add(gltf.scene);
  let yarns = 0;
  let points = 0;
  gltf.scene.traverse((o) => {
    if (o.isLine || o.isMesh) {
      yarns += 1;
      points += o.geometry.attributes.position.count;
    }
  });
  scene.add(new THREE.HemisphereLight(0xffffff, 0x888888, 2.5));

  // Frame the yarn: look at its centre from the front, a little above.
  const bounds = new THREE.Box3().setFromObject(gltf.scene);
  const centre = bounds.getCenter(new THREE.Vector3());
  const size = bounds.getSize(new THREE.Vector3());
  const radius = Math.max(size.length() / 2, 1);
  const camera = new THREE.PerspectiveCamera(40, 1, radius / 100, radius * 100);
  const dist = radius / Math.sin(THREE.MathUtils.degToRad(20)) * 1.05;
  camera.position.copy(centre).add(new THREE.Vector3(0.45, 0.35, 1).normalize().multiplyScalar(dist));
  camera.lookAt(centre);

  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.copy(centre);
  controls.enableDamping = true;
  controls.update();

  const resize = () => {
    const w = Math.max(box.clientWidth, 100);
    const h = Math.max(box.clientHeight, 100);
    renderer.setSize(w, h, true);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
  };
  // Render on demand: a frame when the view changes (the damped controls ask
  // for more frames while they settle), none while nothing moves.
  let pending = false;
  const render = () => {
    pending = false;
    controls.update();
    renderer.render(scene, camera);
    page.yarn = { yarns, points, width: renderer.domElement.width, height: renderer.domElement.height };
  };
  const requestRender = () => {
    if (!pending) {
      pending = true;
      requestAnimationFrame(render);
    }
  };
  controls.addEventListener('change', requestRender);
  const observer = new ResizeObserver(() => {
    resize();
    requestRender();
  });
  observer.observe(box);
  resize();
  render();
  viewer = { renderer, controls, observer };
}

// --- machines --------------------------------------------------------------------------

// Fills the machine list from GET /v1/machines (built-in profiles and those
// shops defined) once a key is there; the built-in choices in the page stay
// when the server cannot be asked.
async function loadMachines() {
  if (!apiKey()) return;
  try {
    const res = await api('/v1/machines');
    const list = await res.json();
    const select = $('machine');
    const keep = select.value;
    select.replaceChildren(...list.profiles.map((p) => {
      const o = document.createElement('option');
      o.value = p.name;
      const needles = p.needles ? `, ${p.needles.max - p.needles.min + 1} needles` : '';
      o.textContent = `${p.name}: ${p.machine || 'machine'}, ${p.gauge} gauge${needles}${p.builtin ? '' : ' (shop profile)'}`;
      if (p.description) o.title = p.description;
      return o;
    }));
    const names = list.profiles.map((p) => p.name);
    select.value = names.includes(keep) ? keep : (names.includes(list.default) ? list.default : names[0]);
    page.machines = names;
  } catch (e) {
    page.errors.push(`machines: ${e.message}`);
  }
}

// --- start -----------------------------------------------------------------------------

$('api-key').value = sessionStorage.getItem('knitd-key') || '';
$('api-key').addEventListener('change', loadMachines);
loadMachines();
$('order-form').addEventListener('submit', submit);
document.body.dataset.ready = 'true';
