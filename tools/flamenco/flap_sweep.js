// SPDX-License-Identifier: GPL-3.0-or-later
//
// "Flap: evolve seeds", a Flamenco 3 job type (issue 18): `python -m flap_addon sweep` spread
// over a farm. Each seed's run is one task, run by whichever worker is free, in
// OUTPUT/seed-S on shared storage; when all are done one task writes OUTPUT/sweep.csv and
// copies the best run to OUTPUT/best/, as the sweep does on one machine. Install: README.md here.
//
// The Manager's API as Flamenco's source defines it (projects.blender.org/studio/flamenco):
// internal/manager/job_compilers/author.go (author.Task(name, type), author.Command(name,
// parameters), task.addCommand, task.addDependency, job.addTask, which copies the task: its
// dependencies must be added before), scripts.go (the globals author, path, print; the file
// compiled in strict mode; the job type named after it, flap_sweep.js: "flap-sweep"), the
// Worker's `exec` command (web/project-website/content/usage/jobs-tasks-commands/commands.md:
// {exe, args}, run directly, not through a shell) and api_impl's replaceTaskVariables (Manager
// variables such as {python} expanded in exe and in every argument, for the worker's platform).

const JOB_TYPE = {
    label: "Flap: evolve seeds",
    description: "Evolve one Flap run per seed, a task each, then tabulate them and copy the best run",
    settings: [
        { key: "python", type: "string", required: true, default: "python3",
          description: "Python 3.11 on the workers, with Flap's requirements: a path, a command on PATH, "
              + "or a Manager variable such as {python}" },
        { key: "flap_folder", type: "string", subtype: "dir_path", required: true,
          description: "The folder holding flap_addon/ and presets/, as the workers see it (a Flap checkout)" },
        { key: "preset", type: "string", required: true, default: "paper",
          description: "Settings: a preset's name (default, natural, paper, quick, tuned) or a .json settings file" },
        { key: "creature", type: "string", subtype: "file_path", default: "",
          description: "A .creature.npz from Export MuJoCo; empty: the built-in paper creature" },
        { key: "seeds", type: "string", required: true, default: "1-8",
          description: "Seeds and ranges, a task each: 1-32, 1,4,9 or 1-4,9" },
        { key: "generations", type: "int32", required: true, default: 100, propargs: { min: 1 },
          description: "Generations each seed's run reaches" },
        { key: "threads", type: "int32", required: true, default: 0, propargs: { min: 0 },
          description: "Simulation threads of a task (0: all the worker's CPUs); results do not depend on it" },
        { key: "output_folder", type: "string", subtype: "dir_path", required: true,
          description: "Shared folder of the runs (seed-S), sweep.csv and best/; "
              + "a job into it again goes on where the last one stopped" },
    ],
};

// Python run on a worker as `PYTHON -c FLAP FLAP_FOLDER ARGS...`: Flap's command line, its
// engine imported from FLAP_FOLDER (an `exec` command cannot set PYTHONPATH).
const FLAP = "import sys; sys.path.insert(0, sys.argv.pop(1)); from flap_addon.cli import main; "
    + "sys.exit(main(sys.argv[1:]))";

function compileJob(job) {
    const settings = job.settings;
    const seeds = parseSeeds(settings.seeds);
    if (!Number.isInteger(settings.generations) || settings.generations < 1) {
        throw new Error(`Setting "generations" must be a whole number, 1 or more, not ${settings.generations}`);
    }
    const generations = String(settings.generations);
    const runSettings = ["--preset", settings.preset]
        .concat(settings.creature ? ["--creature", settings.creature] : []);

    // A seed's task starts its run, or resumes the one a worker that died left (a requeued
    // task), or leaves a finished one alone: `sweep` of that seed, without the table and best/,
    // which tasks ending together would write over each other. The summary writes them.
    const sweep = ["sweep", "--generations", generations, "--out", settings.output_folder].concat(runSettings);
    const summary = author.Task("sweep-summary", "misc");
    summary.addCommand(flapCommand(settings, sweep.concat(["--seeds", seeds.join(",")])));
    for (const seed of seeds) {
        const task = author.Task(`seed-${seed}`, "misc");
        task.addCommand(flapCommand(settings, sweep.concat(["--seeds", String(seed), "--no-table", "--threads",
            String(settings.threads)])));
        job.addTask(task);
        summary.addDependency(task);
    }
    job.addTask(summary);
}

function flapCommand(settings, args) {
    return author.Command("exec", { exe: settings.python, args: ["-c", FLAP, settings.flap_folder].concat(args) });
}

// flap_addon.evolution.sweep.parse_seeds, read alike: the seeds in order, each once; bad text is
// refused at submission, before any task exists.
function parseSeeds(text) {
    const seeds = new Set();
    for (const part of String(text).split(",")) {
        const found = /^\s*(\d+)\s*(?:-\s*(\d+)\s*)?$/.exec(part);
        const first = found === null ? NaN : Number(found[1]);
        const last = found === null || found[2] === undefined ? first : Number(found[2]);
        if (!(last >= first)) {
            throw new Error(`Setting "seeds" takes seeds and ranges such as 1-32 or 1,4,9, not '${text}'`);
        }
        for (let seed = first; seed <= last; seed++) {
            seeds.add(seed);
        }
    }
    return Array.from(seeds);
}
