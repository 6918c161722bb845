"""cablekit.flow"""
