"""cablekit.evaluate"""
