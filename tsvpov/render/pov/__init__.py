"""What speaks POV-Ray: scene emission (:mod:`.scene`) and running POV-Ray (:mod:`.povray`)."""
