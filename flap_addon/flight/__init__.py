"""The flight task and its physics: settings, the MuJoCo model, drag, the controller, the simulator."""
