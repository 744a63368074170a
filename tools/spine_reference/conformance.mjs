// Bone world transforms and attachment world vertices of a Spine skeleton, every animation at
// every 24 fps frame, computed by spine-core 4.2.119: the reference of conformance.py.
//
//   node conformance.mjs SKELETON.json|SKELETON.skel ATLAS.atlas OUT.json [--skin NAME]
//       [--runtime 3.8|4.1|4.2 [--spine-ts spine-ts/build/spine-core.js of the 3.8 branch]]
//       (default 4.2; 4.1: spine-core 4.1.56; 3.8: the official spine-ts 3.8 build)
//
// Per animation and frame f (time f / 24 s, frames 0 .. floor(24 * duration)): the setup pose,
// Animation.apply (alpha 1, MixBlend.setup), updateWorldTransform; then every bone's
// [a, b, c, d, worldX, worldY] (y up, skeleton at the origin, scale 1) and, per slot, its
// attachment's name and world vertices (regions: the four corners with their UVs; meshes and
// clipping polygons: every vertex). Every animation is played from frame 0 as a runtime plays
// it, as reference.mjs plays physics42: frame f is Skeleton.update(1 / 24) (f > 0), the
// setup pose, Animation.apply from the frame before ((f - 1) / 24, -1 for frame 0) to f / 24,
// so that physics reset keys fire when the playback passes them, then
// updateWorldTransform(Physics.update). The atlas is read by spine-core's own loader (no
// textures); the skeleton may be any 4.2 JSON (conformance.py --exports plays our exports) or
// 4.2 binary (.skel, read by spine-core's SkeletonBinary).

import fs from "node:fs";

import path from "node:path";

import * as S42 from "spine-core-4.2";
import * as S41 from "spine-core-4.1";

function main() {
  const [skeletonFile, atlasFile, outFile, ...rest] = process.argv.slice(2);
  const skinIndex = rest.indexOf("--skin");
  const skin = skinIndex >= 0 ? rest[skinIndex + 1] : null;
  const runtimeIndex = rest.indexOf("--runtime");
  const runtime = runtimeIndex >= 0 ? rest[runtimeIndex + 1] : "4.2";
  const spineTs = rest.indexOf("--spine-ts") >= 0 ? rest[rest.indexOf("--spine-ts") + 1] : null;
  // 3.8: the official spine-ts build of the 3.8 branch (spine-ts/build/spine-core.js, given
  // with --spine-ts; npm has no official 3.8 runtime)
  const S = runtime === "3.8"
    ? new Function(fs.readFileSync(spineTs, "utf8") + "\nreturn spine;")()
    : { "4.1": S41, "4.2": S42 }[runtime];
  const v3 = runtime === "3.8";
  const physics = S.Physics ? S.Physics.update : undefined; // 4.1 has no physics
  const texture = { setFilters() {}, setWraps() {}, dispose() {} };
  let atlas;
  if (v3) { // spine-ts 3.8 takes a page's size from its texture: the PNG's header
    atlas = new S.TextureAtlas(fs.readFileSync(atlasFile, "utf8"), (name) => {
      const png = fs.readFileSync(path.join(path.dirname(atlasFile), name));
      const size = { width: png.readUInt32BE(16), height: png.readUInt32BE(20) };
      return { ...texture, getImage: () => size };
    });
  } else {
    atlas = new S.TextureAtlas(fs.readFileSync(atlasFile, "utf8"));
    for (const page of atlas.pages) // 4.1 asks a mesh's texture for its size
      page.setTexture({ ...texture, getImage: () => ({ width: page.width, height: page.height }) });
  }
  const loader = new S.AtlasAttachmentLoader(atlas);
  const data = /\.skel(\.bytes)?$/i.test(skeletonFile)
    ? new S.SkeletonBinary(loader).readSkeletonData(new Uint8Array(fs.readFileSync(skeletonFile)))
    : new S.SkeletonJson(loader).readSkeletonData(fs.readFileSync(skeletonFile, "utf8"));
  const packages = { "3.8": `spine-ts 3.8 (${spineTs})`, "4.1": "@esotericsoftware/spine-core@4.1.56",
                     "4.2": "@esotericsoftware/spine-core@4.2.119" };
  const out = { package: packages[runtime], bones: data.bones.map((b) => b.name),
                slots: data.slots.map((s) => s.name), animations: {} };
  const round = (v) => Math.round(v * 1e6) / 1e6;
  for (const anim of data.animations) {
    const skeleton = new S.Skeleton(data);
    if (skin) skeleton.setSkinByName(skin);
    skeleton.setSlotsToSetupPose();
    const n = Math.floor(24 * anim.duration + 1e-9) + 1;
    const frames = [];
    for (let f = 0; f < n; f++) {
      if (f > 0 && skeleton.update) skeleton.update(1 / 24); // 4.1: no physics clock
      skeleton.setToSetupPose();
      anim.apply(skeleton, f ? (f - 1) / 24 : -1, f / 24, false, [], 1, S.MixBlend.setup, S.MixDirection.mixIn);
      skeleton.updateWorldTransform(physics);
      const bones = skeleton.bones.map((b) => (b.active ? [b.a, b.b, b.c, b.d, b.worldX, b.worldY].map(round) : null));
      const slots = skeleton.slots.map((slot) => {
        const a = slot.bone.active ? slot.getAttachment() : null;
        if (!a) return null;
        if (a instanceof S.RegionAttachment) {
          const v = new Array(8).fill(0);
          a.computeWorldVertices(v3 ? slot.bone : slot, v, 0, 2);
          return [a.name, "region", v.map(round), Array.from(a.uvs)];
        }
        if (a instanceof S.MeshAttachment || a instanceof S.ClippingAttachment) {
          const v = new Array(a.worldVerticesLength).fill(0);
          a.computeWorldVertices(slot, 0, a.worldVerticesLength, v, 0, 2);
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
