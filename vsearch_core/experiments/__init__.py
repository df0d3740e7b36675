"""Chapter 4 as commands: Table 4.1, the appendix figures and the Ray sweeps."""
