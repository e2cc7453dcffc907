"""Cross-cutting support that every stage may use, and that uses no stage: errors for the
user (:mod:`.errors`), named numbers (:mod:`.constants`), atomic outputs and private
temporary folders (:mod:`.files`), the checked-TOML reader of hairstyle and animation files
(:mod:`.tomlfile`), costs estimated before work and their limits (:mod:`.budget`), optional
dependencies named when missing (:mod:`.extras`), thread fan-out (:mod:`.threads`),
progress counters (:mod:`.progress`), signals and crash points (:mod:`.interrupts`), and
``.npz`` archives written reproducibly and read without trust (:mod:`.arrays`).
"""
