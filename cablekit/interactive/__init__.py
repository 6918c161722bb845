"""cablekit.interactive"""
