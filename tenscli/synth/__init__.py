"""H2 controllers per operating point (Sections 4.1, 4.2.2, 5.3; ``tenscli synth``)."""
