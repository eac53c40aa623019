// SPDX-License-Identifier: GPL-3.0-or-later
// Flamenco job type: bake a folder of assets into pre-fractured pieces with the blade_slice
// extension, one task per asset. Copy this file into the `scripts/` folder next to the
// flamenco-manager executable. Every task runs the command `bake --list-commands` prints:
//   {blender} --background --command blade_slice bake --output=OUTPUT --pieces N --seed S ... -- INPUT
// The workers' Blender must have the blade_slice extension installed and enabled.

const JOB_TYPE = {
  label: "Blade Slice: Bake Assets",
  description: "Shatter each asset into rigid-body pieces (blender -c blade_slice bake), one task per asset",
  settings: [
    { key: "input_dir", type: "string", subtype: "dir_path", required: true,
      description: "Folder the asset paths below are relative to" },
    { key: "assets", type: "string", required: true,
      description: "Asset files relative to the input folder, separated by ';' or new lines (props/crate.glb;barrel.fbx)" },
    { key: "output_dir", type: "string", subtype: "dir_path", required: true,
      description: "Folder for the baked files; subfolders of the assets are kept" },
    { key: "format", type: "string", choices: ["blend", "glb"], default: "blend", description: "What to write" },
    { key: "pieces", type: "int32", default: 8, description: "Pieces per object (2..4096)" },
    { key: "seed", type: "int32", default: 0, description: "Each asset's own seed comes from this and its path in the input folder" },
    { key: "jitter", type: "float", default: 0.3, description: "How far cuts stray from the centre, 0..1" },
    { key: "min_size", type: "float", default: 0.0, description: "Pieces smaller than this are not cut again" },
    { key: "passive", type: "bool", default: false, description: "Pieces rest until something hits them" },
    { key: "physics", type: "bool", default: true, description: "Rigid bodies on the pieces" },
    { key: "ground", type: "bool", default: true, description: "A passive ground under the pieces of a .blend with physics" },
    { key: "pattern", type: "string", choices: ["planes", "voronoi"], default: "planes",
      description: "planes: repeated cuts through each piece's centre; voronoi: cells around points" },
    { key: "source", type: "string", choices: ["random", "verts", "particles", "pencil"], default: "random",
      description: "Where voronoi points come from" },
    { key: "recursion", type: "int32", default: 0, description: "Break every piece again into voronoi cells, this many times" },
    { key: "margin", type: "float", default: 0.0, description: "A gap between voronoi cells, in metres" },
    { key: "glue", type: "float", default: 0.0, description: "Breaking threshold of Fixed constraints between touching pieces (0: no glue)" },
    { key: "resume", type: "bool", default: true,
      description: "Keep outputs newer than their input (a re-queued task does not bake again)" },
  ],
};

function compileJob(job) {
  const settings = job.settings;
  const assets = settings.assets.split(/[;\n]/).map((name) => name.trim()).filter((name) => name.length > 0);
  if (assets.length === 0) {
    throw "no assets given: list the files to bake, relative to the input folder";
  }
  for (const asset of assets) {
    const task = author.Task(`bake ${asset}`, "blender");
    task.addCommand(author.Command("exec", { exe: "{blender}", args: bakeArguments(settings, asset) }));
    job.addTask(task);
  }
}

// The arguments after the executable; the same as `bake --list-commands` prints for the asset.
function bakeArguments(settings, asset) {
  const input = joinPath(settings.input_dir, asset);
  const output = joinPath(settings.output_dir, asset.replace(/\.[^./\\]+$/, "." + settings.format));
  // --output=PATH and the input after "--": a path may start with "-".
  const args = ["--background", "--command", "blade_slice", "bake", `--output=${output}`,
    "--pieces", String(settings.pieces), "--seed", String(settings.seed),
    "--jitter", String(settings.jitter), "--min-size", String(settings.min_size)];
  if (settings.passive) args.push("--passive");
  if (!settings.physics) args.push("--no-physics");
  if (!settings.ground) args.push("--no-ground");
  if (settings.pattern !== "planes") args.push("--pattern", settings.pattern);
  if (settings.source !== "random") args.push("--source", settings.source);
  if (settings.recursion) args.push("--recursion", String(settings.recursion));
  if (settings.margin) args.push("--margin", String(settings.margin));
  if (settings.glue) args.push("--glue", String(settings.glue));
  args.push(`--seed-name=${asset}`); // the seed comes from the asset's path in input_dir, as in a batch
  if (settings.resume) args.push("--resume");
  args.push("--", input);
  return args;
}

function joinPath(folder, name) {
  return folder.replace(/[\/\\]+$/, "") + "/" + name;
}
