"""cablekit.grasp"""
