"""exorun.interpret"""
