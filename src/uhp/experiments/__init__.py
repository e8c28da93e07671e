"""Experiments on the digital twin and their reports: the protocol, the paper's validation,
studies over many robots, the control exercises."""
