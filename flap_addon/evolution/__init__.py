"""The genetic algorithm and its runs: trials, the run on disk, its history and champion, a child process."""
