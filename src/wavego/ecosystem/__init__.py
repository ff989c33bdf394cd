"""Bridges to the robot-learning ecosystem: the Hugging Face hub layout of the shipped
checkpoints (`hub`), LeRobotDataset v3 export (`lerobot_v3`), episode video and rerun recordings
(`episode_media`, `replay`). Each bridge imports its third-party library on use, so the
package costs nothing when unused; install hints name the extra (docs/ecosystem.md)."""
