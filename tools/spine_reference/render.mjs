// Frames of a Spine animation drawn by the official spine-canvaskit renderer, headless.
//
// The reference for tools/spine_reference/psnr.py (pixels) and bench/bench.py (speed):
// the same skeleton, animation and frames as `sakuga-render spine render SKELETON --smooth`,
// on the same camera: a WxH canvas whose pixel (OX, OY) (y down) is the Spine world
// origin, world y up, no scaling (what our `--canvas WxH --origin OX,OY` draws), over
// the same background (transparent or a colour).
//
//   node render.mjs SKELETON.json --atlas A.atlas | --images DIR  --animation NAME
//        --frames 0-47 | 0,5,9  --size 1280x720 --origin OX,OY  [--skin NAME]
//        [--background transparent|#RRGGBB|#RRGGBBAA]  [--out DIR --name NAME]
//
// Frame i is the animation posed at i / 24 s (setup pose, Animation.apply with alpha 1
// and MixBlend.setup, updateWorldTransform), as our renderer samples it; a skeleton with
// physics constraints is played from frame 0 as a runtime plays it (Skeleton.update(1 / 24),
// the animation applied from the frame before, Physics.update; as conformance.mjs), the
// frames not asked for stepped but not drawn, as our smooth render simulates. With --out each
// frame is written as NAME.####.png (straight RGBA, as ours); without, frames are only
// drawn and read back (for timing). The last line of stdout is JSON:
// {"frames": n, "seconds": render time, "encode_seconds": PNG encoding time}.
//
// Loose images (--images DIR, every DIR/**/*.png) are given to spine-canvaskit as a
// one-region-per-page atlas built in memory, so both renderers read the same pixels.
// Packages (pinned exactly in package.json): @esotericsoftware/spine-canvaskit and
// canvaskit-wasm (Skia compiled to WebAssembly; its CPU raster surface needs no browser).

import fs from "node:fs";
import path from "node:path";

import CanvasKitInit from "canvaskit-wasm";
import {
  loadTextureAtlas, loadSkeletonData, SkeletonRenderer, Skeleton, MixBlend, MixDirection, Physics,
} from "@esotericsoftware/spine-canvaskit";

function parseArgs(argv) {
  const out = { skeleton: null, background: "transparent", skin: null, out: null, name: "frame" };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    if (!a.startsWith("--")) { out.skeleton = a; continue; }
    out[a.slice(2)] = argv[++i];
  }
  if (!out.skeleton || !out.frames || !out.size || !out.origin) {
    throw new Error("usage: node render.mjs SKELETON.json (--atlas A | --images DIR) --animation NAME "
                    + "--frames A-B --size WxH --origin X,Y [--background C] [--out DIR --name NAME]");
  }
  return out;
}

function parseFrames(text) {
  const frames = [];
  for (const part of text.split(",")) {
    const m = part.match(/^(\d+)-(\d+)$/);
    if (m) for (let f = +m[1]; f <= +m[2]; f++) frames.push(f);
    else frames.push(+part);
  }
  return frames;
}

function parseColor(ck, text) {
  if (text === "transparent") return ck.Color4f(0, 0, 0, 0);
  const h = text.replace("#", "");
  const c = [0, 2, 4, 6].map((i) => (i < h.length ? parseInt(h.slice(i, i + 2), 16) : 255));
  return ck.Color(c[0], c[1], c[2], c[3] / 255);
}

function pngSize(buffer) {
  return [buffer.readUInt32BE(16), buffer.readUInt32BE(20)];
}

function listPngs(dir, prefix = "") {
  const out = [];
  for (const e of fs.readdirSync(path.join(dir, prefix), { withFileTypes: true })) {
    const rel = prefix ? `${prefix}/${e.name}` : e.name;
    if (e.isDirectory()) out.push(...listPngs(dir, rel));
    else if (e.name.endsWith(".png")) out.push(rel);
  }
  return out.sort();
}

// An atlas text with one page per loose image: page "a/b.png", region "a/b", whole image.
function looseImagesAtlas(dir) {
  let text = "";
  for (const rel of listPngs(dir)) {
    const [w, h] = pngSize(fs.readFileSync(path.join(dir, rel)));
    text += `${rel}\nsize: ${w},${h}\nfilter: Linear,Linear\n${rel.replace(/\.png$/, "")}\n`
            + `bounds: 0,0,${w},${h}\n\n`;
  }
  return text;
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  const ck = await CanvasKitInit();
  const [width, height] = args.size.split("x").map(Number);
  const [ox, oy] = args.origin.split(",").map(Number);
  const readFile = async (p) => fs.readFileSync(p);
  let atlas;
  if (args.images) {
    const dir = path.resolve(args.images);
    const virtual = path.join(dir, "__loose_images__.atlas");
    const text = looseImagesAtlas(dir);
    atlas = await loadTextureAtlas(ck, virtual, async (p) => (p === virtual ? Buffer.from(text) : fs.readFileSync(p)));
  } else {
    atlas = await loadTextureAtlas(ck, path.resolve(args.atlas), readFile);
  }
  const data = await loadSkeletonData(path.resolve(args.skeleton), atlas, readFile);
  const skeleton = new Skeleton(data);
  if (args.skin) skeleton.setSkinByName(args.skin);
  skeleton.setSlotsToSetupPose();
  skeleton.x = ox; // Skeleton.yDown is on in spine-canvaskit: world y up lands at oy - y
  skeleton.y = oy;
  const anim = args.animation ? data.findAnimation(args.animation) : data.animations[0];
  if (args.animation && !anim) throw new Error(`no animation ${args.animation}`);
  const frames = parseFrames(args.frames);
  const surface = ck.MakeSurface(width, height);
  if (!surface) throw new Error("no CanvasKit surface");
  const canvas = surface.getCanvas();
  const renderer = new SkeletonRenderer(ck);
  const background = parseColor(ck, args.background);
  const info = { width, height, colorType: ck.ColorType.RGBA_8888, alphaType: ck.AlphaType.Unpremul,
                 colorSpace: ck.ColorSpace.SRGB };
  if (args.out) fs.mkdirSync(args.out, { recursive: true });
  let seconds = 0;
  let encodeSeconds = 0;
  // With physics, the frames in between are played too (not drawn), from frame 0.
  const physics = data.physicsConstraints.length > 0;
  let played = -1;
  for (const f of frames) {
    const t0 = process.hrtime.bigint();
    if (physics) {
      if (f <= played) throw new Error("physics: give the frames in increasing order");
      for (let k = played + 1; k <= f; k++) {
        if (k) skeleton.update(1 / 24);
        skeleton.setToSetupPose();
        if (anim) anim.apply(skeleton, k ? (k - 1) / 24 : -1, k / 24, false, [], 1, MixBlend.setup, MixDirection.mixIn);
        skeleton.updateWorldTransform(Physics.update);
      }
      played = f;
    } else {
      skeleton.setToSetupPose();
      if (anim) anim.apply(skeleton, f / 24, f / 24, false, [], 1, MixBlend.setup, MixDirection.mixIn);
      skeleton.updateWorldTransform(Physics.pose);
    }
    canvas.clear(background);
    renderer.render(canvas, skeleton);
    const pixels = canvas.readPixels(0, 0, info);
    const t1 = process.hrtime.bigint();
    seconds += Number(t1 - t0) / 1e9;
    if (args.out) {
      const image = ck.MakeImage(info, pixels, width * 4);
      const png = image.encodeToBytes(ck.ImageFormat.PNG, 100);
      image.delete();
      fs.writeFileSync(path.join(args.out, `${args.name}.${String(f).padStart(4, "0")}.png`), png);
      encodeSeconds += Number(process.hrtime.bigint() - t1) / 1e9;
    }
  }
  surface.delete();
  console.log(JSON.stringify({ frames: frames.length, seconds, encode_seconds: encodeSeconds }));
}

main().catch((e) => { console.error(`render.mjs: ${e.message}`); process.exit(2); });
