// Headless Chromium checks of `rigidseg view` pages (run by scripts/test.sh after `npm ci`).
//
//   RIGIDSEG=target/debug/rigidseg node tests/view/view.test.mjs
//
// Builds output folders with the rigidseg binary (the built-in demo creature, so no data files
// are needed), writes view.html for them, opens each from file:// in Debian's chromium (WebGL 2
// through SwiftShader, no GPU) and checks what the page draws and computes. Ends with one line
// "view: N passed, N failed". VIEW_SCREENSHOT=path.png saves a screenshot of the demo page.
// Counts are set through the page's number box (every count) and its slider (logarithmic over
// long ranges, so exact for small counts).
import { chromium } from "playwright-core";
import { execFileSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { pathToFileURL } from "node:url";

const exe = path.resolve(process.env.RIGIDSEG || "target/debug/rigidseg");
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), "rigidseg-view-"));
let passed = 0, failed = 0;

function check(name, ok, detail = "") {
  if (ok) { passed++; console.log(`ok   ${name}`); }
  else { failed++; console.log(`FAIL ${name}${detail ? ": " + detail : ""}`); }
}

function rigidseg(...args) {
  return execFileSync(exe, args, { encoding: "utf8", stdio: ["ignore", "pipe", "pipe"] });
}

// face_labels.npy: int32 little endian after the header.
function readNpy(file) {
  const b = fs.readFileSync(file);
  const headerLen = b.readUInt16LE(8);
  const start = 10 + headerLen;
  const out = [];
  for (let i = start; i < b.length; i += 4) out.push(b.readInt32LE(i));
  return out;
}

function sameArray(a, b) {
  return a.length === b.length && a.every((x, i) => x === b[i]);
}

// The share of faces whose label in `a` maps to their label in `b` under the best one-way
// match (each label of `a` to the label of `b` it shares most faces with).
function agreement(a, b) {
  const counts = new Map();
  a.forEach((x, i) => {
    const m = counts.get(x) || new Map();
    m.set(b[i], (m.get(b[i]) || 0) + 1);
    counts.set(x, m);
  });
  let kept = 0;
  for (const m of counts.values()) kept += Math.max(...m.values());
  return kept / a.length;
}

async function openPage(browser, file, errors) {
  const page = await browser.newPage();
  page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("request", (r) => { if (!r.url().startsWith("file:") && !r.url().startsWith("data:")) errors.push("network: " + r.url()); });
  await page.goto(pathToFileURL(file).href);
  await page.waitForFunction(() => window.rigidseg && window.rigidseg.ready, null, { timeout: 30000 });
  return page;
}

// A fresh profile, passed to chromium as --user-data-dir.
const profile = fs.mkdtempSync(path.join(os.tmpdir(), "rigidseg-chromium-"));
const browser = await chromium.launchPersistentContext(profile, {
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  args: [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync",
    "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
  ],
  viewport: { width: 900, height: 600 },
});

try {
  const demo = path.join(tmp, "demo");
  rigidseg("demo", "-o", demo, "-q");
  const html = path.join(tmp, "demo.html");
  rigidseg("view", demo, "-o", html, "-q");
  const errors = [];
  const page = await openPage(browser, html, errors);
  const info = await page.evaluate(() => window.rigidseg.data);
  const report = JSON.parse(fs.readFileSync(path.join(demo, "report.json"), "utf8"));
  check("page loads from file:// and starts at the automatic count",
    info.automatic === report.d2 && (await page.evaluate(() => window.rigidseg.count())) === report.d2,
    JSON.stringify(info));
  check("the automatic count is marked", (await page.textContent("#auto")).includes(`automatic: ${report.d2}`) &&
    (await page.textContent("#count")).includes("automatic"));
  const colours = await page.evaluate(() => window.rigidseg.canvasColours());
  check("canvas is not blank (WebGL draws several colours)", colours >= 4, `${colours} colours`);

  // The slider over counts: real input events. Within 12 levels of face_labels.npy's count
  // (the default --fitted-levels) the page shows the labels relabel --segments writes, face for
  // face; further away the hierarchy's cut, whose borders relabel refits (the rigid method's
  // written faces follow its fitted vertices), so the same parts on nearly every face.
  const counts = [...new Set([info.min, 1 + info.min, Math.max(info.min, report.d2 - 3), report.d2, report.d2 + 1, report.d2 + 5,
    report.segments + 12, report.segments + 13, Math.floor((report.d2 + info.max) / 2), info.max])].filter((n) => n >= info.min && n <= info.max);
  for (const n of counts) {
    await page.locator("#countbox").fill(String(n));
    await page.locator("#countbox").press("Enter");
    const shown = await page.evaluate(() => window.rigidseg.count());
    const text = await page.textContent("#count");
    const labels = await page.evaluate(() => window.rigidseg.faceLabels());
    const out = path.join(tmp, `relabel-${n}`);
    rigidseg("relabel", demo, "--segments", String(n), "-o", out, "-q");
    const expected = readNpy(path.join(out, "face_labels.npy"));
    if (n === report.segments) {
      check(`count ${n} (number box): page shows ${n} and its labels equal face_labels.npy and relabel --segments ${n}`,
        shown === n && text.startsWith(String(n)) && sameArray(labels, expected) && sameArray(labels, readNpy(path.join(demo, "face_labels.npy"))),
        `shown ${shown} "${text}", ${labels.length} labels vs ${expected.length}`);
    } else if (Math.abs(n - report.segments) <= 12) {
      check(`count ${n} (number box): page shows ${n} and the labels of relabel --segments ${n}, face for face`,
        shown === n && text.startsWith(String(n)) && sameArray(labels, expected),
        `shown ${shown} "${text}", ${labels.length} labels vs ${expected.length}, ${(100 * agreement(labels, expected)).toFixed(1)} % agree`);
    } else {
      const share = labels.length === expected.length ? agreement(labels, expected) : 0;
      check(`count ${n} (number box): page shows ${n}, the parts of relabel --segments ${n} on ${(100 * share).toFixed(1)} % of faces`,
        shown === n && text.startsWith(String(n)) && share > 0.9,
        `shown ${shown} "${text}", ${labels.length} labels vs ${expected.length}`);
    }
    if (n <= report.d2 + 5) {
      // One fewer where a sliver holds no vertex (the level is written without it).
      const segments = new Set(labels).size;
      const drawn = await page.evaluate(() => window.rigidseg.labelsDrawn());
      check(`count ${n}: ${segments} label colours drawn`, drawn.length === segments && segments >= n - 1, `${drawn.length} drawn`);
    }
  }

  // Each count says how far apart the sides of the split that reached it turn, as `levels` does
  // (its row of n − 1 segments is the join that undoes that split).
  {
    const n = report.d2 + 1;
    await page.locator("#countbox").fill(String(n));
    await page.locator("#countbox").press("Enter");
    const text = await page.textContent("#count");
    const levels = JSON.parse(rigidseg("levels", demo, "--json", "--up-to", String(n)));
    const row = levels.levels.find((r) => r.segments === n - 1);
    const expected = `last split turns ${row.turn_degrees.toFixed(1)}° (${row.split_faces[0]} faces)`;
    check(`count ${n}: the page names its last split's turn as levels lists it`, text.includes(expected), `"${text}" vs "${expected}"`);
    await page.locator("#countbox").fill(String(info.min));
    await page.locator("#countbox").press("Enter");
    check(`count ${info.min}: no split reaches the fewest count`, !(await page.textContent("#count")).includes("last split"));
  }

  // The slider itself (logarithmic over a long range): its positions for small counts.
  for (const n of [info.min, report.d2 - 1, report.d2 + 2].filter((n) => n >= info.min && n <= info.max)) {
    const pos = await page.evaluate((n) => window.rigidseg.sliderPosition(n), n);
    await page.locator("#slider").fill(String(pos));
    const shown = await page.evaluate(() => window.rigidseg.count());
    const drawn = await page.evaluate(() => window.rigidseg.labelsDrawn());
    const segments = new Set(await page.evaluate(() => window.rigidseg.faceLabels())).size;
    check(`slider moved to ${n}: shows ${n}, its ${segments} label colours drawn`,
      shown === n && drawn.length === segments && segments >= n - 2, `${shown}, ${drawn.length} drawn`);
  }

  // Picking: a click on the mesh names a part and its face count.
  await page.locator("#auto").click();
  const at = await page.evaluate(() => window.rigidseg.meshPoint());
  await page.mouse.click(at.x, at.y);
  const picked = await page.textContent("#pick");
  const m = /^Part (\d+): ([\d,]+) faces/.exec(picked);
  const sizes = report.segment_sizes;
  check("clicking the mesh shows the part's label and face count",
    m && Number(m[2].replace(/,/g, "")) === sizes[Number(m[1])], picked);
  if (process.env.VIEW_SCREENSHOT) await page.screenshot({ path: process.env.VIEW_SCREENSHOT });
  check("no console errors or network requests", errors.length === 0, errors.join(" | "));
  await page.close();

  // Animation: poses made from the demo mesh (shifted and squashed), embedded and played.
  const obj = fs.readFileSync(path.join(demo, "demo_mesh.obj"), "utf8").split("\n");
  const poses = [0, 1, 2].map((k) => {
    const file = path.join(tmp, `pose-${k}.obj`);
    fs.writeFileSync(file, obj.map((l) => {
      if (!l.startsWith("v ")) return l;
      const [x, y, z] = l.slice(2).trim().split(/\s+/).map(Number);
      return `v ${x + 0.3 * k} ${y * (1 - 0.3 * k)} ${z}`;
    }).join("\n"));
    return file;
  });
  const html3 = path.join(tmp, "anim.html");
  rigidseg("view", demo, "-o", html3, "-q", "--animation", ...poses);
  const errors3 = [];
  const page3 = await openPage(browser, html3, errors3);
  const pixels = async () => page3.evaluate(() => { const c = document.getElementById("view"); return c.toDataURL(); });
  const before = await pixels();
  await page3.locator("#frame").fill("3");
  const frame = await page3.evaluate(() => window.rigidseg.frame());
  await page3.evaluate(() => window.rigidseg.canvasColours());
  const after = await pixels();
  check("an embedded frame plays: the mesh moves", frame === 2 && before !== after && (await page3.textContent("#frameno")) === "3 / 3",
    `frame ${frame}`);
  check("no console errors with animation", errors3.length === 0, errors3.join(" | "));
  await page3.close();

  // Residuals from report.json's motion section, when present.
  const withMotion = path.join(tmp, "motion");
  fs.cpSync(demo, withMotion, { recursive: true });
  const r2 = { ...report, motion: { units: "mesh units", segments: sizes.map((_, i) => ({ label: i, rms_residual: 0.001 * (i + 1) })) } };
  fs.writeFileSync(path.join(withMotion, "report.json"), JSON.stringify(r2));
  const html2 = path.join(tmp, "motion.html");
  rigidseg("view", withMotion, "-o", html2, "-q");
  const errors2 = [];
  const page2 = await openPage(browser, html2, errors2);
  const at2 = await page2.evaluate(() => window.rigidseg.meshPoint());
  await page2.mouse.click(at2.x, at2.y);
  const text2 = await page2.textContent("#pick");
  const m2 = /^Part (\d+):.*rigid residual ([\d.e+-]+) mesh units/.exec(text2);
  check("a motion section's residuals are shown for the picked part",
    m2 && Math.abs(Number(m2[2]) - 0.001 * (Number(m2[1]) + 1)) < 1e-9, text2);
  check("no console errors with residuals", errors2.length === 0, errors2.join(" | "));
  await page2.close();
} catch (e) {
  check("view tests ran to the end", false, e.stack || String(e));
} finally {
  await browser.close();
  fs.rmSync(tmp, { recursive: true, force: true });
  fs.rmSync(profile, { recursive: true, force: true });
}
console.log(`view: ${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
