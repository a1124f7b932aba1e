"""Application layer: the CLI's jobs (composition root: wires skills, trees and the simulator)."""
