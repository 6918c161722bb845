"""cablekit.io"""
