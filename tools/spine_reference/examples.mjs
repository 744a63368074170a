// Bone world transforms of Spine 4.2 skeletons played by spine-core 4.2 at 24 fps, for
// tools/spine_reference/compare_examples.py (a local check on the official example rigs,
// which are not in the repository; not run in CI).
//
// Usage: node examples.mjs OUT_DIR SKELETON.json [SKELETON.json ...]
// Each skeleton is read with the atlas beside it (NAME.atlas, or for NAME-pro.json /
// NAME-ess.json also NAME.atlas; fake textures). Every animation is played from frame 0
// as a runtime plays it (skeleton.update(1/24), the animation applied from the frame before
// to frame / 24, updateWorldTransform(Physics.update)) for its frames 0 .. floor(24 d);
// OUT_DIR/NAME.json gets, per animation, every frame's [a, b, c, d, worldX, worldY] per bone.

import fs from "node:fs";
import path from "node:path";

import * as S from "spine-core-4.2";

const FPS = 24;
const [outDir, ...files] = process.argv.slice(2);
fs.mkdirSync(outDir, { recursive: true });

function atlasOf(file) {
  const base = file.replace(/\.json$/, "");
  const candidates = [base + ".atlas", base.replace(/-(ess|pro)$/, "") + ".atlas"];
  const found = candidates.find((c) => fs.existsSync(c));
  if (!found) throw new Error(`no atlas for ${file}`);
  const atlas = new S.TextureAtlas(fs.readFileSync(found, "utf8"));
  const texture = { setFilters() {}, setWraps() {}, dispose() {} };
  for (const page of atlas.pages) page.setTexture(texture);
  return atlas;
}

for (const file of files) {
  const json = new S.SkeletonJson(new S.AtlasAttachmentLoader(atlasOf(file)));
  const data = json.readSkeletonData(fs.readFileSync(file, "utf8"));
  const result = { skeleton: path.basename(file), bones: data.bones.map((b) => b.name), animations: {} };
  for (const anim of data.animations) {
    const skeleton = new S.Skeleton(data);
    skeleton.setSlotsToSetupPose();
    const n = Math.floor(anim.duration * FPS + 1e-6) + 1;
    const frames = [];
    for (let k = 0; k < n; k++) {
      if (k) skeleton.update(1 / FPS);
      skeleton.setToSetupPose();
      anim.apply(skeleton, k ? (k - 1) / FPS : -1, k / FPS, false, [], 1, S.MixBlend.setup, S.MixDirection.mixIn);
      skeleton.updateWorldTransform(S.Physics.update);
      frames.push(skeleton.bones.map((b) => [b.a, b.b, b.c, b.d, b.worldX, b.worldY]));
    }
    result.animations[anim.name] = frames;
  }
  const out = path.join(outDir, path.basename(file).replace(/\.json$/, ".bones.json"));
  fs.writeFileSync(out, JSON.stringify(result));
  console.log(`${file}: ${data.animations.length} animations -> ${out}`);
}
