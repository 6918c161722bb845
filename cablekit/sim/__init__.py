"""cablekit.sim"""
