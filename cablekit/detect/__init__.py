"""cablekit.detect"""
