"""Qualitative spatial relations: QTC state chains (``qtc``) and the QTC HMMs (``hmm``) of seed 003."""
