// Bone world transforms and attachment world vertices of a Spine skeleton, every animation at
// every 24 fps frame, computed by the official runtime of the skeleton's version: the
// reference of conformance.py.
//
//   node conformance.mjs SKELETON.json|SKELETON.skel ATLAS.atlas OUT.json --runtime VERSION
//        [--skin NAME[,NAME...]]
//        [--spine-ts FILE]
//
// VERSION is the runtime to play it with (conformance.py passes the skeleton's own version):
//   4.0, 4.1, 4.2, 4.3  the official @esotericsoftware/spine-core releases pinned in package.json;
//   3.7, 3.8            the official spine-ts build of that branch (spine-ts/build/spine-core.js of
//                       EsotericSoftware/spine-runtimes, given with --spine-ts; npm has no official
//                       runtime before 4.0; conformance.py takes it out of a spine-runtimes git dir).
//
// Per animation and frame f (time f / 24 s, frames 0 .. floor(24 * duration)): the setup pose,
// Animation.apply (alpha 1, MixBlend.setup), updateWorldTransform; then every bone's
// [a, b, c, d, worldX, worldY] (y up, skeleton at the origin, scale 1) and, per slot, its
// attachment's name and world vertices (regions: the four corners with their UVs; meshes and
// clipping polygons: every vertex). Every animation is played from frame 0 as a runtime plays
// it, as reference.mjs plays physics42: frame f is Skeleton.update(1 / 24) (f > 0), the
// setup pose, Animation.apply from the frame before ((f - 1) / 24, -1 for frame 0) to f / 24,
// so that physics reset keys fire when the playback passes them, then
// updateWorldTransform(Physics.update). The atlas is read by the runtime's own loader (no
// textures); a .skel is read by the runtime's SkeletonBinary.

import fs from "node:fs";
import path from "node:path";

import * as s41 from "spine-core-4.1";
import * as s42 from "spine-core-4.2";
import * as s43 from "spine-core-4.3";

// 4.0's ES modules import without file extensions, which Node does not resolve: its IIFE bundle
const s40 = new Function(fs.readFileSync(new URL("node_modules/spine-core-4.0/dist/iife/spine-core.js",
                                                  import.meta.url), "utf8") + "\nreturn spine;")();
const PACKAGES = { "4.0": [s40, "4.0.31"], "4.1": [s41, "4.1.56"], "4.2": [s42, "4.2.119"],
                   "4.3": [s43, "4.3.13"] };

function option(rest, name) {
  const i = rest.indexOf(name);
  return i >= 0 ? rest[i + 1] : null;
}

// The runtime's spine namespace and how this version's API differs.
function runtime(version, spineTs) {
  if (version === "3.7" || version === "3.8") {
    if (!spineTs) throw new Error(`--spine-ts FILE is needed for a ${version} runtime`);
    const S = new Function(fs.readFileSync(spineTs, "utf8") + "\nreturn spine;")();
    return { S, name: `spine-ts ${version} (${spineTs.split("/").pop()})`, major: 3 };
  }
  if (!(version in PACKAGES)) throw new Error(`no runtime for Spine ${version}`);
  const [S, v] = PACKAGES[version];
  return { S, name: `@esotericsoftware/spine-core@${v}`, major: 4, minor: Number(version.split(".")[1]) };
}

function main() {
  const [skeletonFile, atlasFile, outFile, ...rest] = process.argv.slice(2);
  const skin = option(rest, "--skin");
  const version = option(rest, "--runtime") || "4.2";
  const rt = runtime(version, option(rest, "--spine-ts"));
  const S = rt.S;
  const texture = { setFilters() {}, setWraps() {}, dispose() {} };
  let atlas;
  if (rt.major === 3) { // spine-ts 3.x takes a page's size from its texture: the PNG's header
    const pageTexture = (name) => {
      const png = fs.readFileSync(path.join(path.dirname(atlasFile), name));
      const size = { width: png.readUInt32BE(16), height: png.readUInt32BE(20) };
      return { ...texture, getImage() { return size; } };
    };
    atlas = new S.TextureAtlas(fs.readFileSync(atlasFile, "utf8"), pageTexture);
  } else {
    atlas = new S.TextureAtlas(fs.readFileSync(atlasFile, "utf8"));
    for (const page of atlas.pages) { // 4.0's meshes ask the texture for the page's size
      const size = { width: page.width, height: page.height };
      page.setTexture({ ...texture, getImage() { return size; } });
    }
  }
  const loader = new S.AtlasAttachmentLoader(atlas);
  const data = /\.skel(\.bytes)?$/i.test(skeletonFile) // a binary skeleton: SkeletonBinary
    ? new S.SkeletonBinary(loader).readSkeletonData(new Uint8Array(fs.readFileSync(skeletonFile)))
    : new S.SkeletonJson(loader).readSkeletonData(fs.readFileSync(skeletonFile, "utf8"));
  const out = { package: rt.name, bones: data.bones.map((b) => b.name),
                slots: data.slots.map((s) => s.name), animations: {} };
  const round = (v) => Math.round(v * 1e6) / 1e6;
  const v43 = rt.major === 4 && rt.minor >= 3;
  for (const anim of data.animations) {
    const skeleton = new S.Skeleton(data);
    if (skin && skin.includes(",") && !data.findSkin(skin)) { // skins worn together: Skin.addSkin
      const combined = new S.Skin(skin);
      for (const name of skin.split(",")) combined.addSkin(data.findSkin(name));
      skeleton.setSkin(combined);
    } else if (skin) (skeleton.setSkinByName ? skeleton.setSkinByName(skin) : skeleton.setSkin(skin));
    if (v43) skeleton.setupPoseSlots(); else skeleton.setSlotsToSetupPose();
    const n = Math.floor(24 * anim.duration + 1e-9) + 1;
    const frames = [];
    for (let f = 0; f < n; f++) {
      if (f > 0 && skeleton.update) skeleton.update(1 / 24);
      const last = f ? (f - 1) / 24 : -1;
      if (v43) {
        skeleton.setupPose();
        anim.apply(skeleton, last, f / 24, false, [], 1, S.MixFrom.setup, false, false, false);
        skeleton.updateWorldTransform(S.Physics.update);
      } else {
        skeleton.setToSetupPose();
        anim.apply(skeleton, last, f / 24, false, [], 1, S.MixBlend.setup, S.MixDirection.mixIn);
        if (rt.major === 4 && rt.minor >= 2) skeleton.updateWorldTransform(S.Physics.update);
        else skeleton.updateWorldTransform();
      }
      const bones = skeleton.bones.map((b) => {
        const p = v43 ? b.appliedPose : b;
        return b.active !== false ? [p.a, p.b, p.c, p.d, p.worldX, p.worldY].map(round) : null;
      });
      const slots = skeleton.slots.map((slot) => {
        const a = slot.bone.active !== false ? (v43 ? slot.appliedPose.attachment : slot.getAttachment()) : null;
        if (!a) return null;
        if (a instanceof S.RegionAttachment) {
          const v = new Array(8).fill(0);
          if (v43) a.computeWorldVertices(slot, a.getOffsets(slot.appliedPose), v, 0, 2);
          else a.computeWorldVertices(rt.major === 3 || rt.minor === 0 ? slot.bone : slot, v, 0, 2);
          const uvs = v43 ? a.sequence.getUVs(a.sequence.resolveIndex(slot.appliedPose)) : a.uvs;
          return [a.name, "region", v.map(round), Array.from(uvs)];
        }
        if (a instanceof S.MeshAttachment || a instanceof S.ClippingAttachment) {
          const v = new Array(a.worldVerticesLength).fill(0);
          if (v43) a.computeWorldVertices(skeleton, slot, 0, a.worldVerticesLength, v, 0, 2);
          else a.computeWorldVertices(slot, 0, a.worldVerticesLength, v, 0, 2);
          return [a.name, a instanceof S.MeshAttachment ? "mesh" : "clip", v.map(round)];
        }
        return [a.name, "other"];
      });
      frames.push({ bones, slots });
    }
    out.animations[anim.name] = frames;
  }
  fs.writeFileSync(outFile, JSON.stringify(out));
}

main();
