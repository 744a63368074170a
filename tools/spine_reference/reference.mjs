// Reference poses from the Spine runtimes, for tests/test_spine.py.
//
// For every case of tests/spine/cases.json it loads the skeleton with the runtime
// whose major.minor matches the data, applies each animation at each sample
// time (setup pose, then Animation.apply with alpha 1 and MixBlend.setup, then
// updateWorldTransform) and records, per bone, the world transform
// [a, b, c, d, worldX, worldY]; per slot its attachment name, colour and, for
// every fourth sample, its region attachment's world vertices and UVs; and the
// draw order (slot indices). Bones and slots are listed by index (names once per file). It also plays the sakuga exports (tests/spine/exported/) at every
// 24 fps frame. Cases with physics ("play") are played frame after frame (see `played`). Output: tests/spine/reference/<case>.json (committed).
//
// Runtimes (package.json pins them exactly):
//   4.1, 4.2  the official @esotericsoftware/spine-core releases;
//   3.7, 3.8  npm has no official spine-core before 4.0: @pixi-spine/runtime-3.x,
//             pixi-spine's port of the official spine-ts 3.x core, with its
//             y-down option turned off (settings.yDown = false) so it computes
//             what spine-ts computes.
//
// Run: make spine-reference   (cd tools/spine_reference && npm ci && node reference.mjs)

import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

import * as s41 from "spine-core-4.1";
import * as s42 from "spine-core-4.2";
import * as s37 from "@pixi-spine/runtime-3.7";
import * as s38 from "@pixi-spine/runtime-3.8";
import { settings as pixiSettings, MixBlend as PixiMixBlend, MixDirection as PixiMixDirection } from "@pixi-spine/base";

pixiSettings.yDown = false;

const HERE = path.dirname(fileURLToPath(import.meta.url));
const FIXTURES = path.resolve(HERE, "../../tests/spine");
const OUT = path.join(FIXTURES, "reference");

const RUNTIMES = {
  "3.7": { S: s37, pixi: true, version: "@pixi-spine/runtime-3.7" },
  "3.8": { S: s38, pixi: true, version: "@pixi-spine/runtime-3.8" },
  "4.1": { S: s41, pixi: false, version: "spine-core-4.1" },
  "4.2": { S: s42, pixi: false, version: "spine-core-4.2" },
};

function packageVersion(name) {
  const file = path.join(HERE, "node_modules", name, "package.json");
  return JSON.parse(fs.readFileSync(file, "utf8")).version;
}

function pngSize(file) {
  const b = fs.readFileSync(file);
  return [b.readUInt32BE(16), b.readUInt32BE(20)];
}

const round = (v) => Math.round(v * 1e7) / 1e7; // far below the tests' 1e-4 px

// Regions for the stub attachment loader: from an atlas (read by spine-core's own
// TextureAtlas, which reads both the 3.x and the 4.x syntax) or from loose PNGs.
function regionTable(c, skeletonDir) {
  if (c.atlas) {
    const atlas = new s42.TextureAtlas(fs.readFileSync(path.join(skeletonDir, c.atlas), "utf8"));
    const table = {};
    for (const r of atlas.regions) {
      if (!(r.name in table)) {
        table[r.name] = {
          u: r.u, v: r.v, u2: r.u2, v2: r.v2, width: r.width, height: r.height,
          originalWidth: r.originalWidth, originalHeight: r.originalHeight,
          offsetX: r.offsetX, offsetY: r.offsetY, degrees: r.degrees, rotate: r.degrees == 90,
        };
      }
    }
    return (p) => table[p];
  }
  const dir = path.join(skeletonDir, c.images);
  return (p) => {
    const [w, h] = pngSize(path.join(dir, p + ".png"));
    return { u: 0, v: 0, u2: 1, v2: 1, width: w, height: h, originalWidth: w, originalHeight: h,
             offsetX: 0, offsetY: 0, degrees: 0, rotate: false };
  };
}

function stubLoader(S, regionOf, pixi) {
  return {
    newRegionAttachment(skin, name, p, sequence) {
      if (sequence && !pixi) { // every frame's region, as the atlas loader does
        for (let i = 0; i < sequence.regions.length; i++) sequence.regions[i] = regionOf(sequence.getPath(p, i));
        const a = new S.RegionAttachment(name, p);
        a.sequence = sequence;
        return a;
      }
      const region = regionOf(p);
      if (!region) throw new Error(`no region ${p}`);
      const a = pixi ? new S.RegionAttachment(name) : new S.RegionAttachment(name, p);
      if (pixi) a.setRegion(region);
      else a.region = region;
      return a;
    },
    newMeshAttachment(skin, name, p, sequence) {
      if (pixi) return null;
      const a = new S.MeshAttachment(name, p);
      if (sequence) {
        for (let i = 0; i < sequence.regions.length; i++) sequence.regions[i] = regionOf(sequence.getPath(p, i));
        a.sequence = sequence;
        return a;
      }
      const region = regionOf(p);
      if (!region) return null;
      a.region = region;
      return a;
    },
    newBoundingBoxAttachment() { return null; },
    newPathAttachment(skin, name) { return pixi ? null : new S.PathAttachment(name); },
    newPointAttachment() { return null; },
    newClippingAttachment(skin, name) { return pixi ? null : new S.ClippingAttachment(name); },
  };
}

function loadSkeleton(c, file) {
  const rt = RUNTIMES[c.runtime];
  const S = rt.S;
  const text = fs.readFileSync(file, "utf8");
  let loader;
  if (!rt.pixi && c.atlas) { // the official atlas loader over the real atlas (fake textures)
    const atlas = new S.TextureAtlas(fs.readFileSync(path.join(FIXTURES, c.atlas), "utf8"));
    const texture = { setFilters() {}, setWraps() {}, dispose() {} };
    for (const page of atlas.pages) page.setTexture(texture);
    loader = new S.AtlasAttachmentLoader(atlas);
  } else {
    loader = stubLoader(S, regionTable(c, FIXTURES), rt.pixi);
  }
  const json = new S.SkeletonJson(loader);
  const data = json.readSkeletonData(rt.pixi ? JSON.parse(text) : text);
  if (rt.pixi) { // pixi-spine leaves the region offsets to its renderer: compute them as spine-ts does
    for (const skin of data.skins) {
      for (const perSlot of skin.attachments) { // one dictionary per slot index
        for (const a of Object.values(perSlot || {})) {
          if (a instanceof S.RegionAttachment) a.updateOffset();
        }
      }
    }
  }
  return { S, rt, data };
}

function boneWorld(rt, b) {
  if (rt.pixi) { // pixi's Matrix: a, c on the first row (Spine's a, b), b, d on the second
    const m = b.matrix;
    return [m.a, m.c, m.b, m.d, m.tx, m.ty];
  }
  return [b.a, b.b, b.c, b.d, b.worldX, b.worldY];
}

// `last` and `dt`: a played frame (physics cases): the skeleton's time moves on by dt
// (skeleton.update) and the animation is applied from `last` to `t` (its reset keys fire).
function pose(ctx, skeleton, anim, t, withVertices, last = t, dt = 0) {
  const { S, rt } = ctx;
  if (dt) skeleton.update(dt);
  skeleton.setToSetupPose();
  if (anim) {
    const blend = rt.pixi ? PixiMixBlend.setup : S.MixBlend.setup;
    const dir = rt.pixi ? PixiMixDirection.mixIn : S.MixDirection.mixIn;
    anim.apply(skeleton, last, t, false, [], 1, blend, dir);
  }
  if (S.Physics) skeleton.updateWorldTransform(S.Physics.update);
  else skeleton.updateWorldTransform();
  const bones = skeleton.bones.map((b) => boneWorld(rt, b).map(round));
  const slots = skeleton.slots.map((slot) => {
    const a = slot.getAttachment();
    const entry = [a ? a.name : null, [slot.color.r, slot.color.g, slot.color.b, slot.color.a].map(round)];
    if (withVertices && a && a instanceof S.RegionAttachment) {
      const v = new Array(8).fill(0);
      a.computeWorldVertices(rt.pixi ? slot.bone : slot, v, 0, 2);
      entry.push(v.map(round), Array.from(a.uvs).map(round));
    } else if (withVertices && a && !rt.pixi && (a instanceof S.MeshAttachment
                                                  || a instanceof S.ClippingAttachment)) {
      const v = new Array(a.worldVerticesLength).fill(0);
      a.computeWorldVertices(slot, 0, a.worldVerticesLength, v, 0, 2);
      entry.push(v.map(round), a instanceof S.MeshAttachment ? "mesh" : "clip");
    }
    return entry;
  });
  const seq = skeleton.slots.map((s) => (s.getAttachment() && s.getAttachment().sequence ? s.sequenceIndex : null));
  const dark = skeleton.slots.map((s) => (s.darkColor ? [s.darkColor.r, s.darkColor.g, s.darkColor.b].map(round) : null));
  return { t, bones, order: skeleton.drawOrder.map((s) => s.data.index), slots, dark, seq };
}

// Samples list bones and slots by index: these are their names, in setup order.
function names(data) {
  return { bones: data.bones.map((b) => b.name), slots: data.slots.map((s) => s.name) };
}

// Physics: the animation played from frame 0 at 24 fps as a runtime plays it
// (skeleton.update(1/24), the animation applied at frame / 24 from the frame before,
// updateWorldTransform(Physics.update)); a time between frames f and f + 1 is one more
// update by t - f / 24 from frame f, on a skeleton played to frame f.
const FPS = 24;
function played(ctx, newSkeleton, anim, times, withVertices) {
  const out = [];
  const frames = times.filter((t) => Math.abs(t * FPS - Math.round(t * FPS)) < 1e-9);
  const n = Math.round(Math.max(...frames) * FPS) + 1;
  let skeleton = newSkeleton();
  const byFrame = {};
  for (let k = 0; k < n; k++) {
    byFrame[k] = pose(ctx, skeleton, anim, k / FPS, withVertices(k), k ? (k - 1) / FPS : -1, k ? 1 / FPS : 0);
  }
  times.forEach((t, i) => {
    const k = Math.round(t * FPS);
    if (Math.abs(t * FPS - k) < 1e-9) { out.push({ ...byFrame[k], t }); return; }
    const f = Math.min(Math.floor(t * FPS), n - 1);
    skeleton = newSkeleton();
    for (let j = 0; j <= f; j++) pose(ctx, skeleton, anim, j / FPS, false, j ? (j - 1) / FPS : -1, j ? 1 / FPS : 0);
    out.push(pose(ctx, skeleton, anim, t, withVertices(i), f / FPS, t - f / FPS));
  });
  return out;
}

function run() {
  const cases = JSON.parse(fs.readFileSync(path.join(FIXTURES, "cases.json"), "utf8"));
  fs.mkdirSync(OUT, { recursive: true });
  for (const c of cases.cases) {
    const ctx = loadSkeleton(c, path.join(FIXTURES, c.skeleton));
    const result = { case: c.name, runtime: c.runtime,
                     package: `${ctx.rt.version}@${packageVersion(ctx.rt.version)}`,
                     ...names(ctx.data), samples: [] };
    for (const group of c.samples) {
      const skeleton = new ctx.S.Skeleton(ctx.data);
      if (group.skin) skeleton.setSkinByName(group.skin);
      skeleton.setSlotsToSetupPose();
      const anim = ctx.data.findAnimation(group.animation);
      if (c.play) {
        const newSkeleton = () => {
          const sk = new ctx.S.Skeleton(ctx.data);
          if (group.skin) sk.setSkinByName(group.skin);
          sk.setSlotsToSetupPose();
          return sk;
        };
        for (const p of played(ctx, newSkeleton, anim, group.times, (i) => i % 4 == 0))
          result.samples.push({ skin: group.skin, animation: group.animation, ...p });
        continue;
      }
      group.times.forEach((t, i) => {
        const p = pose(ctx, skeleton, anim, t, i % 4 == 0);
        result.samples.push({ skin: group.skin, animation: group.animation, ...p });
      });
    }
    fs.writeFileSync(path.join(OUT, `${c.name}.json`), JSON.stringify(result) + "\n");
    console.log(`${c.name}: ${result.samples.length} samples with ${result.package}`);
  }
  for (const e of cases.exports) {
    const ctx = loadSkeleton(e, path.join(FIXTURES, e.skeleton));
    const skeleton = new ctx.S.Skeleton(ctx.data);
    skeleton.setSlotsToSetupPose();
    const anim = ctx.data.findAnimation(e.animation_played);
    const result = { case: e.name, runtime: e.runtime, animation: e.animation_played,
                     package: `${ctx.rt.version}@${packageVersion(ctx.rt.version)}`,
                     duration: anim.duration, ...names(ctx.data), samples: [] };
    if (e.play) {
      const newSkeleton = () => { const sk = new ctx.S.Skeleton(ctx.data); sk.setSlotsToSetupPose(); return sk; };
      const times = e.frames.map((f) => f / FPS);
      played(ctx, newSkeleton, anim, times, () => !!e.meshes).forEach((p, i) => result.samples.push({ frame: e.frames[i], ...p }));
    } else {
      for (const f of e.frames) result.samples.push({ frame: f, ...pose(ctx, skeleton, anim, f / 24, !!e.meshes) });
    }
    fs.writeFileSync(path.join(OUT, `${e.name}.json`), JSON.stringify(result) + "\n");
    console.log(`${e.name}: ${result.samples.length} frames with ${result.package}`);
  }
}

run();
