# Conformance suite: generated valid/invalid .btfz files with golden outputs (see README.md here).
