"""cablekit.multiview"""
