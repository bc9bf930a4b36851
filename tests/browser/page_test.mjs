// The storefront page in a real browser: headless Chromium (Debian's
// chromium package) driven by playwright-core. Starts knitd on a free
// loopback port with a fresh database and a storefront key, opens the page,
// orders a mesh, waits for the job, and checks what a person would see:
// the preview pictures decoded, the 3D yarn drew (pixels not all one colour)
// and turns when dragged, the knitout downloads, and the page asked nothing of
// any host but knitd (it works offline). Leaves page.png (a screenshot) and
// knitd.log in --out (and page-running.png, taken while the job runs).
//
//   node page_test.mjs --knitd BIN --web DIR --node-modules DIR --mesh FILE --out DIR
//                      [--chromium PATH] [--size MM] [--machine NAME] [--timeout-s S]
// Exit 0 passed, 1 failed, 77 skipped (no chromium; CTest SKIP_RETURN_CODE).
import { spawn, execFileSync } from 'node:child_process';
import fs from 'node:fs';
import http from 'node:http';
import os from 'node:os';
import path from 'node:path';
import { pathToFileURL } from 'node:url';

const args = {};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
const need = ['knitd', 'web', 'node-modules', 'mesh', 'out'];
for (const k of need) {
  if (!args[k]) {
    console.error(`page_test: --${k} is required (${need.map((n) => `--${n}`).join(' ')})`);
    process.exit(2);
  }
}
const chromiumPath = args.chromium || '/usr/bin/chromium';
const size = args.size || '150';
const machine = args.machine || 'swg091n2';
const timeoutMs = 1000 * Number(args['timeout-s'] || 240);

if (!fs.existsSync(chromiumPath)) {
  console.log(`SKIP: no Chromium at ${chromiumPath} (deploy/install-deps.sh installs Debian's chromium)`);
  process.exit(77);
}

let failures = 0;
const started = Date.now();
const stamp = () => `[${((Date.now() - started) / 1000).toFixed(1)} s]`;
const ok = (what) => console.log(`ok   ${what} ${stamp()}`);
const bad = (what) => {
  console.log(`FAIL ${what} ${stamp()}`);
  failures += 1;
};
const check = (what, cond) => (cond ? ok(what) : bad(what));

fs.mkdirSync(args.out, { recursive: true });
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'knitd-browser-test.'));
const db = path.join(tmp, 'k.db');
const logFile = path.join(args.out, 'knitd.log');

// A storefront key in a fresh database.
const key = execFileSync(args.knitd, ['keys', 'create', '--role', 'storefront', '--db', db], {
  encoding: 'utf8',
  stdio: ['ignore', 'pipe', 'ignore'],
}).trim();
check('a storefront key was created', key.length > 10);

// knitd on free loopback ports; it prints "grpc_port=N http_port=M".
const log = fs.openSync(logFile, 'w');
const knitd = spawn(
  args.knitd,
  // A short task lease makes the worker report progress twice a second.
  ['--db', db, '--grpc', '127.0.0.1:0', '--http', '127.0.0.1:0', '--workers', '1', '--task-lease-ms', '1500',
   '--web-dir', args.web],
  { stdio: ['ignore', 'pipe', log] },
);
const port = await new Promise((resolve, reject) => {
  let out = '';
  const timer = setTimeout(() => reject(new Error('knitd did not print its ports within 20 s')), 20000);
  knitd.stdout.on('data', (d) => {
    out += d;
    const m = out.match(/http_port=(\d+)/);
    if (m) {
      clearTimeout(timer);
      resolve(Number(m[1]));
    }
  });
  knitd.on('exit', (code) => reject(new Error(`knitd exited (${code}) before serving; see ${logFile}`)));
});
const base = `http://127.0.0.1:${port}`;
console.log(`page_test: knitd at ${base}, web ${args.web}`);

// The static files, straight over HTTP: types, and nothing outside the folder.
for (const [p, status, type] of [
  ['/', 200, 'text/html'],
  ['/app.js', 200, 'text/javascript'],
  ['/style.css', 200, 'text/css'],
  ['/vendor/three/build/three.module.js', 200, 'text/javascript'],
  ['/../../etc/passwd', 404, ''],
  ['/%2e%2e/%2e%2e/etc/passwd', 404, ''],
  ['/vendor//three/LICENSE.txt', 404, ''],
  ['/vendor/three/LICENSE.txt', 200, 'text/plain'],
  ['/no-such-file.json', 404, ''],
]) {
  // node:http sends the path as written (fetch would resolve the dots first).
  const r = await new Promise((resolve) => {
    http.get({ host: '127.0.0.1', port, path: p }, (res) => {
      res.resume();
      resolve({ status: res.statusCode, type: res.headers['content-type'] || '' });
    }).on('error', (e) => resolve({ status: String(e), type: '' }));
  });
  check(`GET ${p} gives ${status}${type ? ` (${type})` : ''}`, r.status === status && r.type.startsWith(type));
}
const unauth = await fetch(`${base}/v1/jobs`);
check('GET /v1/jobs without a key is still refused (401)', unauth.status === 401);

const { chromium } = await import(pathToFileURL(path.join(args['node-modules'], 'playwright-core', 'index.mjs')).href);
let browser;
const stopAll = async () => {
  if (browser) await browser.close().catch(() => {});
  if (knitd.exitCode === null) {
    knitd.kill('SIGTERM');
    await new Promise((r) => {
      const t = setTimeout(() => {
        knitd.kill('SIGKILL');
        r();
      }, 15000);
      knitd.on('exit', () => {
        clearTimeout(t);
        r();
      });
    });
  }
  fs.rmSync(tmp, { recursive: true, force: true });
};

try {
  browser = await chromium.launch({
    executablePath: chromiumPath,
    headless: true,
    // WebGL on the CPU (SwiftShader through ANGLE): no GPU on test machines.
    args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
  });
  const context = await browser.newContext({ viewport: { width: 1400, height: 1000 }, acceptDownloads: true });
  const page = await context.newPage();
  const foreign = [];
  const pageErrors = [];
  page.on('request', (r) => {
    const u = r.url();
    if (!u.startsWith(base + '/') && !u.startsWith('blob:') && !u.startsWith('data:')) foreign.push(u);
  });
  page.on('pageerror', (e) => pageErrors.push(String(e)));
  page.on('console', (m) => {
    if (m.type() === 'error') pageErrors.push(`console: ${m.text()}`);
  });

  const res = await page.goto(base + '/');
  check('GET / serves the page', res && res.status() === 200 && (res.headers()['content-type'] || '').startsWith('text/html'));
  await page.waitForSelector('body[data-ready="true"]', { timeout: 20000 });
  ok('the page and three.js loaded (app.js ran)');

  await page.fill('#api-key', key);
  await page.dispatchEvent('#api-key', 'change');
  const machines = await page.waitForFunction(() => window.knitdPage.machines, null, { timeout: 10000 })
    .then((h) => h.jsonValue()).catch(() => null);
  check(`the machine list comes from GET /v1/machines (${machines})`,
        Array.isArray(machines) && machines.includes('swg091n2') && machines.includes('kniterate'));
  await page.setInputFiles('#mesh', args.mesh);
  await page.fill('#size', size);
  await page.selectOption('#machine', machine);
  await page.selectOption('#decrease', 'k2tog');
  await page.selectOption('#end', 'bind-off');
  await page.selectOption('#rows', 'incremental');
  const t0 = Date.now();
  await page.click('#submit');
  // A picture of the page while the job runs (not checked: a fast machine may finish first).
  await page.waitForFunction(() => window.knitdPage.progressEvents > 0 || window.knitdPage.state === 'ready', null,
                             { timeout: timeoutMs, polling: 50 }).catch(() => {});
  await page.screenshot({ path: path.join(args.out, 'page-running.png'), fullPage: true }).catch(() => {});
  await page.waitForFunction(
    () => {
      const p = window.knitdPage;
      if (['failed', 'cancelled', 'error'].includes(p.state)) return true;
      return p.state === 'ready' && p.yarn && p.previews['pattern.png'] && p.previews['timeline.svg'] &&
        !document.getElementById('downloads').hidden;
    },
    null,
    { timeout: timeoutMs, polling: 250 },
  );
  const state = await page.evaluate(() => ({ state: window.knitdPage.state, errors: window.knitdPage.errors, job: window.knitdPage.job }));
  check(`the job of ${path.basename(args.mesh)} (size ${size}, ${machine}) reached ready in ${((Date.now() - t0) / 1000).toFixed(1)} s` +
        (state.state === 'ready' ? '' : ` (state ${state.state}: ${state.errors.join('; ')})`), state.state === 'ready');
  if (state.state !== 'ready') {
    // Nothing further to check; keep a picture of what the page showed.
    await page.screenshot({ path: path.join(args.out, 'page.png'), fullPage: true });
    throw new Error(`stopping: the job did not get ready (screenshot in ${path.join(args.out, 'page.png')})`);
  }

  check(`the order carries the decreases chosen on the page (params ${JSON.stringify(state.job && state.job.params)})`,
        !!state.job && !!state.job.params && state.job.params.decrease === 'k2tog');
  check(`the order carries the finish chosen on the page (params ${JSON.stringify(state.job && state.job.params)})`,
        !!state.job && !!state.job.params && state.job.params.end === 'bind-off');
  check(`the order carries the rows chosen on the page (params ${JSON.stringify(state.job && state.job.params)})`,
        !!state.job && !!state.job.params && state.job.params.rows === 'incremental');

  const events = await page.$$eval('#events li', (li) => li.map((x) => x.textContent));
  const progressEvents = await page.evaluate(() => window.knitdPage.progressEvents);
  check(`the job was followed live over SSE (${events.length} events listed, ${progressEvents} progress updates shown)`,
        events.some((e) => e.includes('→ designing')) && events.some((e) => e.includes('→ ready')));
  const progressed = await page.$eval('#progress', (p) => p.value);
  check('the progress bar is full', progressed === 1);

  const imgs = await page.$$eval('#previews img', (list) =>
    list.map((i) => ({ id: i.id, complete: i.complete, w: i.naturalWidth, h: i.naturalHeight, src: i.src.slice(0, 5) })));
  for (const i of imgs) check(`preview <img id=${i.id}> decoded (${i.w} x ${i.h} px)`, i.complete && i.w > 0 && i.h > 0 && i.src === 'blob:');

  // The 3D view: read the WebGL canvas (preserveDrawingBuffer) through a 2D canvas.
  const pixels = () =>
    page.evaluate(() => {
      const gl = document.getElementById('yarn-canvas');
      if (!gl) return null;
      const c = document.createElement('canvas');
      c.width = gl.width;
      c.height = gl.height;
      const g = c.getContext('2d');
      g.drawImage(gl, 0, 0);
      const d = g.getImageData(0, 0, c.width, c.height).data;
      const colours = new Map();
      let hash = 0;
      for (let i = 0; i < d.length; i += 4) {
        const v = (d[i] << 16) | (d[i + 1] << 8) | d[i + 2];
        colours.set(v, (colours.get(v) || 0) + 1);
        hash = (hash * 31 + v + i) | 0;
      }
      const top = Math.max(...colours.values());
      return { width: c.width, height: c.height, colours: colours.size, other: d.length / 4 - top, hash };
    });
  // The canvas may lie below the fold, and the mouse only reaches the
  // viewport: scroll to it first (before the first picture, so that only the
  // drag can change it).
  if (await page.locator('#yarn-canvas').count()) await page.locator('#yarn-canvas').scrollIntoViewIfNeeded();
  await page.waitForTimeout(300);
  const before = await pixels();
  check('the 3D canvas exists', before !== null);
  if (before) {
    check(`the 3D canvas drew yarn: ${before.colours} colours, ${before.other} of ${before.width * before.height} pixels ` +
          'not background', before.colours > 1 && before.other > 200);
    // Orbit: drag across the canvas; the picture must change.
    const box = await page.locator('#yarn-canvas').boundingBox();
    await page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width / 2 + 160, box.y + box.height / 2 + 40, { steps: 12 });
    await page.mouse.up();
    await page.waitForTimeout(600);
    const after = await pixels();
    check('dragging orbits the yarn (the picture changed)', after && after.hash !== before.hash && after.colours > 1);
  }

  // The knitout download.
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#download-program')]);
  const saved = path.join(args.out, 'program.k');
  await download.saveAs(saved);
  const k = fs.readFileSync(saved, 'utf8');
  check(`the knitout downloads (${k.length} bytes, ${download.suggestedFilename()})`,
        k.startsWith(';!knitout-2') && download.suggestedFilename() === 'program.k');

  check(`the page asked no other host (offline)${foreign.length ? ': ' + foreign.slice(0, 3).join(', ') : ''}`, foreign.length === 0);
  check(`no script errors${pageErrors.length ? ': ' + pageErrors.slice(0, 3).join(' | ') : ''}`, pageErrors.length === 0);

  // Screenshot of the finished order.
  await page.waitForTimeout(300);
  const shot = path.join(args.out, 'page.png');
  await page.screenshot({ path: shot, fullPage: true });
  check(`screenshot saved to ${shot}`, fs.statSync(shot).size > 10000);

  // A wrong key is refused with the server's message.
  await page.fill('#api-key', 'not-a-key');
  await page.click('#submit');
  await page.waitForFunction(() => window.knitdPage.state === 'error', null, { timeout: 20000 }).catch(() => {});
  const refused = await page.evaluate(() => ({ state: window.knitdPage.state, error: document.getElementById('error').textContent }));
  check(`a wrong key is refused on the page ("${refused.error}")`, refused.state === 'error' && /UNAUTHENTICATED|unauth/i.test(refused.error));

} catch (e) {
  bad(`unexpected: ${e.stack || e}`);
} finally {
  await stopAll();
}
console.log(failures === 0 ? 'page_test: all passed' : `page_test: ${failures} failed (knitd log: ${logFile})`);
process.exit(failures === 0 ? 0 : 1);
