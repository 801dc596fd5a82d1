// A rig through gltf-transform 4.5's commands, as its CLI runs them:
//   node gltf-transform.mjs IN.glb OUT.glb COMMAND [COMMAND ...]
// The CLI package needs Node 20 (Debian 12 has 18) and sharp; its commands
// are these functions of @gltf-transform/functions (pinned by
// package-lock.json) with the CLI's defaults, and the CLI's own session
// (unpartition before writing a GLB), so the rigs are the ones it writes.
import { NodeIO, PropertyType } from '@gltf-transform/core';
import { ALL_EXTENSIONS } from '@gltf-transform/extensions';
import {
    dedup, flatten, join, prune, quantize, reorder, sparse, unpartition, unweld, weld,
} from '@gltf-transform/functions';
import { MeshoptEncoder } from 'meshoptimizer';

const [input, output, ...steps] = process.argv.slice(2);
if (!input || !output || steps.length === 0) {
    console.error('usage: node gltf-transform.mjs IN.glb OUT.glb COMMAND [COMMAND ...]');
    process.exit(2);
}
await MeshoptEncoder.ready;
// Each command's transforms (cli.ts in @gltf-transform/cli 4.5.1).
const transforms = {
    dedup: () => [dedup()],
    flatten: () => [flatten()],
    // "Implicitly runs dedup and flatten commands first".
    join: () => [dedup({ propertyTypes: [PropertyType.MATERIAL] }), flatten(), join()],
    prune: () => [prune()],
    quantize: () => [quantize()],
    reorder: () => [reorder({ encoder: MeshoptEncoder })],
    sparse: () => [sparse()],
    unweld: () => [unweld()],
    weld: () => [weld()],
};
const unknown = steps.filter((s) => !(s in transforms));
if (unknown.length > 0) {
    console.error(`unknown command ${unknown.join(', ')}: one of ${Object.keys(transforms).join(', ')}`);
    process.exit(2);
}
const io = new NodeIO().registerExtensions(ALL_EXTENSIONS);
const document = await io.read(input);
await document.transform(...steps.flatMap((s) => transforms[s]()), unpartition());
await io.write(output, document);
