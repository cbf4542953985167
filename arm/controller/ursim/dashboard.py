"""Replies of the simulated dashboard server (port 29999): one text line per request line."""

from __future__ import annotations

from arm.controller.ursim.controller import (
    PAUSED,
    PLAYING,
    SAFETY_NORMAL,
    SAFETY_PROTECTIVE_STOP,
    SimController,
)

WELCOME = "Connected: Universal Robots Dashboard Server"
SERIAL_NUMBER = "20235500001"
_SAFETY_NAMES = {1: "NORMAL", 2: "REDUCED", 3: "PROTECTIVE_STOP", 7: "ROBOT_EMERGENCY_STOP"}
_RUNTIME_NAMES = {0: "STOPPING", 1: "STOPPED", 2: "PLAYING", 3: "PAUSING", 4: "PAUSED"}


def answer(ctrl: SimController, line: str, version: str, robot_model: str) -> tuple[str, bool]:
    """The reply to one dashboard request and whether the server then closes the connection.

    Args:
        ctrl: the simulated controller (the caller holds ``ctrl.lock``).
        line: the request without its newline.
        version: PolyScope version "major.minor.bugfix.build".
        robot_model: what ``get robot model`` answers (``UR5``).
    """
    request = line.strip()
    word = request.lower()
    program = ctrl.program_name or "<unnamed>"
    if word == "polyscopeversion":
        return f"URSoftware {version} (Jan 01 2026)", False
    if word == "get serial number":
        return SERIAL_NUMBER, False
    if word == "is in remote control":
        return "true", False
    if word == "stop":
        ctrl.stop_program()
        return "Stopped", False
    if word == "play":
        if ctrl.resume_program():
            return "Starting program", False
        return "Failed to execute: play", False
    if word == "pause":
        if ctrl.runtime_state == PLAYING:
            ctrl.runtime_state = PAUSED
            return "Pausing program", False
        return "Failed to execute: pause", False
    if word == "running":
        return f"Program running: {str(ctrl.runtime_state == PLAYING).lower()}", False
    if word == "programstate":
        return f"{_RUNTIME_NAMES.get(ctrl.runtime_state, 'STOPPED')} {program}", False
    if word == "robotmode":
        return "Robotmode: RUNNING", False
    if word == "safetymode":
        return f"Safetymode: {_SAFETY_NAMES.get(ctrl.safety_mode, 'FAULT')}", False
    if word == "safetystatus":
        return f"Safetystatus: {_SAFETY_NAMES.get(ctrl.safety_mode, 'FAULT')}", False
    if word == "unlock protective stop":
        if ctrl.safety_mode == SAFETY_PROTECTIVE_STOP:
            ctrl.clear_faults()
            return "Protective stop releasing", False
        if ctrl.safety_mode == SAFETY_NORMAL:
            return "Protective stop releasing", False
        return "Cannot unlock protective stop until 5s after occurrence. Always inspect", False
    if word == "close safety popup":
        return "closing safety popup", False
    if word == "close popup":
        return "closing popup", False
    if word.startswith("popup"):
        return "showing popup", False
    if word == "power on":
        return "Powering on", False
    if word == "power off":
        return "Powering off", False
    if word == "brake release":
        return "Brake releasing", False
    if word == "get robot model":
        return robot_model, False
    if word == "get loaded program":
        return f"Loaded program: {program}", False
    if word == "isprogramsaved":
        return f"true {program}", False
    if word.startswith("load "):
        return f"Loading program: {request[5:]}", False
    if word.startswith("addtolog"):
        return "Added log message", False
    if word.startswith("setuserrole"):
        return f"Setting user role: {request[12:]}", False
    if word == "restart safety":
        ctrl.clear_faults()
        return "Restarting safety", False
    if word == "shutdown":
        return "Shutting down", True
    if word == "quit":
        return "Disconnected", True
    return f"could not understand: '{request}'", False
