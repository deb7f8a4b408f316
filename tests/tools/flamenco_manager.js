// Flamenco Manager's job compiler, as much of it as compiling a job takes, under Node.js:
//
//     node flamenco_manager.js JOB_TYPE.js SETTINGS_JSON
//
// prints {"jobType": JOB_TYPE, "tasks": [{name, type, commands, dependencies}]} as JSON, each
// dependency by its task's name; an error thrown by the compiler goes to stderr, exit status 1.
// The globals are those of internal/manager/job_compilers/scripts.go (author, path, print; the
// script in strict mode), and job.addTask copies the task as author.go's AddTask does.
"use strict";
const fs = require("fs");
const nodePath = require("path");
const vm = require("vm");

const [scriptFile, settingsJson] = process.argv.slice(2);

class AuthoredTask {
    constructor(name, type) {
        this.name = name;
        this.type = type;
        this.commands = [];
        this.dependencies = [];
    }

    addCommand(command) {
        this.commands.push(command);
    }

    addDependency(task) {
        this.dependencies.push(task);
    }
}

const author = {
    Task(name, type) {
        if (!String(name).trim() || !String(type).trim()) {
            throw new Error("author.Task(name, type): name and type are required");
        }
        return new AuthoredTask(String(name).trim(), String(type).trim());
    },
    Command(name, parameters) {
        return { name, parameters };
    },
};

const tasks = [];
const job = {
    name: "flamenco_manager.js",
    created: new Date(),
    settings: JSON.parse(settingsJson),
    addTask(task) {  // what is added to the task later is not in the job
        tasks.push({ name: task.name, type: task.type, commands: task.commands.slice(),
                     dependencies: task.dependencies.map((dependency) => dependency.name) });
    },
};

const manager = vm.createContext({
    author,
    print: (...values) => console.error(...values),
    path: { basename: nodePath.posix.basename, dirname: nodePath.posix.dirname, join: nodePath.posix.join,
            stem: (file) => nodePath.posix.parse(file).name },
});
try {
    vm.runInContext(`"use strict"; ${fs.readFileSync(scriptFile, "utf8")}`, manager, { filename: scriptFile });
    vm.runInContext("compileJob", manager)(job);
    process.stdout.write(JSON.stringify({ jobType: vm.runInContext("JOB_TYPE", manager), tasks }));
} catch (error) {
    process.stderr.write(`${error}\n`);
    process.exit(1);
}
