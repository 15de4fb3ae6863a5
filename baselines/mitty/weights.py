"""Build, save and load Mitty's components; a weights directory is one of:

```
tiny (trainer output, shipped default)      wan (the real model)
  mitty.json                                  mitty.json            {"kind": "wan", "base": WAN_DIR, ...}
  transformer/config.json + *.safetensors     adapter_config.json   PEFT LoRA (r = alpha = 96)
  codec/config.json + *.safetensors           adapter_model.safetensors
  text_encoder/config.json + *.safetensors    extras.safetensors    cond_patch_embedding (trainable copy)
  extras.safetensors
```

A trainer output folder (``checkpoints/step-N/`` inside) resolves to its latest complete checkpoint
(``mitty.json`` is written last, atomically, so a checkpoint without it is incomplete and skipped).
A bare diffusers Wan 2.2 directory (``model_index.json``) loads as an *untrained* Mitty (no LoRA;
the condition embedding is a copy of the base patch embedding), recorded as such.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import torch

from h2r_bench.atomic import write_json_atomic
from h2r_bench.baselines.mitty.config import CONFIG_FILE, ModelConfig, MittyConfigError, read_config_json

EXTRAS_FILE = "extras.safetensors"
ADAPTER_CONFIG = "adapter_config.json"
ADAPTER_WEIGHTS = "adapter_model.safetensors"
CHECKPOINTS = "checkpoints"
SHIPPED = Path(__file__).parent / "weights"
SHIPPED_NAME = "h2r_bench/baselines/mitty/weights"  # how records name it: not where this copy is installed
CONFIGS = Path(__file__).parent / "configs"


@dataclass
class MittyComponents:
    config: ModelConfig
    transformer: torch.nn.Module  # MittyTransformer
    codec: torch.nn.Module
    text_encoder: torch.nn.Module
    source: str = ""  # where the weights came from (recorded in metrics.json)


def build_tiny(config: ModelConfig, seed: int = 0) -> MittyComponents:
    """Freshly initialised tiny components (the trainer fits the codec and trains the rest)."""
    from diffusers import WanTransformer3DModel

    from h2r_bench.baselines.mitty.codec import PatchPCACodec
    from h2r_bench.baselines.mitty.text import HashTextEncoder
    from h2r_bench.baselines.mitty.transformer import MittyTransformer, tiny_wan_config

    torch.manual_seed(seed)
    config.transformer = tiny_wan_config(**config.transformer)
    config.transformer["patch_size"] = list(config.transformer["patch_size"])
    wan = WanTransformer3DModel(**config.transformer)
    text = HashTextEncoder(**config.text_encoder)
    if text.config.dim != wan.config.text_dim:
        raise MittyConfigError(f"text_encoder.dim {text.config.dim} != transformer.text_dim {wan.config.text_dim}")
    transformer = MittyTransformer(wan, config.variant, sigma_data=config.sigma_data,
                                   num_train_timesteps=config.num_train_timesteps)
    return MittyComponents(config, transformer, PatchPCACodec(**config.codec), text, "fresh")


def build_wan(config: ModelConfig, base: str | Path, dtype: torch.dtype = torch.bfloat16) -> MittyComponents:
    """The real model from a diffusers-format Wan 2.2 directory; LoRA added (not loaded) when ``config.lora``."""
    from diffusers import AutoencoderKLWan, WanTransformer3DModel
    from transformers import AutoTokenizer, UMT5EncoderModel

    from h2r_bench.baselines.mitty.codec import WanVAECodec
    from h2r_bench.baselines.mitty.text import UMT5TextEncoder
    from h2r_bench.baselines.mitty.transformer import MittyTransformer

    base = Path(base).expanduser()
    missing = [s for s in ("model_index.json", "transformer", "vae", "text_encoder", "tokenizer") if not (base / s).exists()]
    if missing:
        raise MittyConfigError(f"{base}: not a diffusers-format Wan 2.2 directory (missing {', '.join(missing)}); "
                               "expected e.g. Wan2.2-TI2V-5B-Diffusers with model_index.json, transformer/, vae/, text_encoder/, tokenizer/")
    wan = WanTransformer3DModel.from_pretrained(base, subfolder="transformer", torch_dtype=dtype)
    vae = AutoencoderKLWan.from_pretrained(base, subfolder="vae", torch_dtype=torch.float32)
    text = UMT5EncoderModel.from_pretrained(base, subfolder="text_encoder", torch_dtype=dtype)
    tokenizer = AutoTokenizer.from_pretrained(base, subfolder="tokenizer")
    config.base = str(base)
    transformer = MittyTransformer(wan, config.variant)
    if config.lora:
        add_lora(wan, config.lora)
    return MittyComponents(config, transformer, WanVAECodec(vae), UMT5TextEncoder(text, tokenizer), str(base))


# -- LoRA (peft, through diffusers' PeftAdapterMixin) -------------------------------------------------------
def lora_config(lora: dict):
    from peft import LoraConfig

    return LoraConfig(r=int(lora["r"]), lora_alpha=int(lora["alpha"]), target_modules=list(lora["target_modules"]),
                      lora_dropout=float(lora.get("dropout", 0.0)), init_lora_weights=True)


def add_lora(wan, lora: dict) -> None:
    wan.add_adapter(lora_config(lora))


def save_lora(wan, folder: Path) -> None:
    from peft.utils import get_peft_model_state_dict
    from safetensors.torch import save_file

    state = {k: v.detach().contiguous().cpu() for k, v in get_peft_model_state_dict(wan).items()}
    wan.peft_config["default"].save_pretrained(str(folder))
    _save_safetensors(state, folder / ADAPTER_WEIGHTS)


def load_lora(wan, folder: Path) -> None:
    from peft import LoraConfig
    from peft.utils import set_peft_model_state_dict
    from safetensors.torch import load_file

    for name in (ADAPTER_CONFIG, ADAPTER_WEIGHTS):
        if not (folder / name).is_file():
            raise MittyConfigError(f"{folder}: no {name} (a PEFT LoRA needs {ADAPTER_CONFIG} and {ADAPTER_WEIGHTS})")
    cfg = LoraConfig.from_pretrained(str(folder))
    if getattr(wan, "peft_config", None):
        wan.delete_adapters("default")
    wan.add_adapter(cfg)
    result = set_peft_model_state_dict(wan, _safetensors(load_file, folder / ADAPTER_WEIGHTS))
    unexpected = getattr(result, "unexpected_keys", None) or []
    missing = [k for k in (getattr(result, "missing_keys", None) or []) if "lora_" in k]
    if unexpected or missing:
        raise MittyConfigError(f"{folder / ADAPTER_WEIGHTS}: does not fit the base transformer "
                               f"(unexpected {unexpected[:3]}, missing {missing[:3]})")


# -- save / load ---------------------------------------------------------------------------------------------
def _save_safetensors(state: dict[str, torch.Tensor], path: Path) -> None:
    from safetensors.torch import save_file

    tmp = path.with_name(f".{path.name}.tmp")
    save_file(state, str(tmp))
    tmp.replace(path)


def extras_state(transformer) -> dict[str, torch.Tensor]:
    return {f"cond_patch_embedding.{k}": v.detach().contiguous().cpu() for k, v in transformer.cond_patch_embedding.state_dict().items()}


def save_components(comps: MittyComponents, folder: str | Path) -> Path:
    """Write ``comps`` to ``folder``; ``mitty.json`` last, so its presence means the folder is complete."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    wan = comps.transformer.wan
    if comps.config.kind == "tiny":
        wan.save_pretrained(folder / "transformer", safe_serialization=True)
        comps.codec.save_pretrained(folder / "codec", safe_serialization=True)
        comps.text_encoder.save_pretrained(folder / "text_encoder", safe_serialization=True)
    elif comps.config.lora:
        save_lora(wan, folder)
    _save_safetensors(extras_state(comps.transformer), folder / EXTRAS_FILE)
    write_json_atomic(folder / CONFIG_FILE, comps.config.to_dict())
    return folder


def latest_checkpoint(folder: Path) -> Path | None:
    """The highest-numbered complete ``checkpoints/step-N`` of a trainer output folder, if any."""
    found = []
    for p in (folder / CHECKPOINTS).glob("step-*"):
        m = re.fullmatch(r"step-(\d+)", p.name)
        if m and (p / CONFIG_FILE).is_file():
            found.append((int(m.group(1)), p))
    return max(found)[1] if found else None


def resolve_weights(folder: str | Path) -> Path:
    """The folder holding ``mitty.json`` (itself, or a trainer output's latest checkpoint); errors name ``folder``."""
    folder = Path(folder).expanduser()
    if not folder.is_dir():
        raise MittyConfigError(f"weights={folder}: no such directory")
    if (folder / CONFIG_FILE).is_file() or (folder / "model_index.json").is_file():
        return folder
    latest = latest_checkpoint(folder)
    if latest is None:
        raise MittyConfigError(f"weights={folder}: not a Mitty weights directory (no {CONFIG_FILE}, no complete "
                               f"{CHECKPOINTS}/step-N/, no model_index.json of a diffusers Wan 2.2 directory)")
    return latest


def load_components(folder: str | Path, base: str | Path | None = None, dtype: torch.dtype = torch.bfloat16) -> MittyComponents:
    """Load a weights directory (see the module docstring); ``base`` overrides a wan config's base directory."""
    from safetensors.torch import load_file

    folder = resolve_weights(folder)
    if not (folder / CONFIG_FILE).is_file():  # a bare diffusers Wan directory: untrained Mitty
        comps = build_wan(ModelConfig(kind="wan", lora=None), folder, dtype)
        comps.source = f"{folder} (base Wan 2.2 weights, no Mitty LoRA: untrained)"
        return comps
    config = ModelConfig.from_dict(read_config_json(folder / CONFIG_FILE, str(folder / CONFIG_FILE)),
                                   str(folder / CONFIG_FILE))
    if config.kind == "tiny":
        from diffusers import WanTransformer3DModel

        from h2r_bench.baselines.mitty.codec import PatchPCACodec
        from h2r_bench.baselines.mitty.text import HashTextEncoder
        from h2r_bench.baselines.mitty.transformer import MittyTransformer

        for sub in ("transformer", "codec", "text_encoder"):
            if not (folder / sub / "config.json").is_file():
                raise MittyConfigError(f"{folder}: tiny Mitty weights lack {sub}/config.json")
        wan = load_checked(WanTransformer3DModel, folder / "transformer")
        transformer = MittyTransformer(wan, config.variant, sigma_data=config.sigma_data,
                                       num_train_timesteps=config.num_train_timesteps)
        codec = load_checked(PatchPCACodec, folder / "codec")
        text = load_checked(HashTextEncoder, folder / "text_encoder")
        comps = MittyComponents(config, transformer, codec, text, str(folder))
    else:
        wan_base = base or config.base
        if not wan_base:
            raise MittyConfigError(f"{folder / CONFIG_FILE}: kind 'wan' needs a base directory (give --model-arg base=WAN_DIR)")
        lora = config.lora
        config.lora = None
        comps = build_wan(config, wan_base, dtype)
        config.lora = lora
        if lora:
            load_lora(comps.transformer.wan, folder)
        comps.source = f"{folder} (LoRA) on {wan_base}"
    if not (folder / EXTRAS_FILE).is_file():
        raise MittyConfigError(f"{folder}: no {EXTRAS_FILE} (the condition patch embedding)")
    extras = _safetensors(load_file, folder / EXTRAS_FILE)
    cond = {k.removeprefix("cond_patch_embedding."): v for k, v in extras.items() if k.startswith("cond_patch_embedding.")}
    try:
        comps.transformer.cond_patch_embedding.load_state_dict(cond)
    except RuntimeError as err:
        raise MittyConfigError(f"{folder / EXTRAS_FILE}: does not fit the transformer ({err})") from err
    return comps


def _safetensors(read, path: Path):
    """``read(path)`` of a safetensors file, or ``MittyConfigError`` naming it (garbage, truncated, not safetensors)."""
    try:
        return read(str(path))
    except Exception as err:  # noqa: BLE001 - safetensors raises its own SafetensorError and OSError, ValueError
        raise MittyConfigError(f"{path}: not a readable safetensors file ({type(err).__name__}: {str(err)[:120]})") from None


def load_checked(cls, folder: Path):
    """``cls.from_pretrained(folder)`` once its weights hold exactly the keys and shapes its config's model has:
    a garbage, corrupt or foreign file is an error naming the file and the missing keys, not a traceback."""
    from safetensors import safe_open

    files = sorted(Path(folder).glob("*.safetensors"))
    if not files:
        raise MittyConfigError(f"{folder}: no .safetensors weights file")
    try:
        with torch.device("meta"):  # the expected keys and shapes, without allocating the weights
            model = cls.from_config(cls.load_config(folder))
    except Exception as err:  # noqa: BLE001 - a config that builds no model, whatever the reason
        raise MittyConfigError(f"{folder / 'config.json'}: does not describe a {cls.__name__} ({str(err)[:160]})") from None
    expected = {k: tuple(v.shape) for k, v in model.state_dict().items()}
    found: dict[str, tuple[int, ...]] = {}
    for path in files:
        def shapes(name: str, path=path) -> dict[str, tuple[int, ...]]:
            with safe_open(name, "pt") as f:
                return {k: tuple(f.get_slice(k).get_shape()) for k in f.keys()}

        found.update(_safetensors(shapes, path))
    missing = sorted(set(expected) - set(found))
    unexpected = sorted(set(found) - set(expected))
    wrong = sorted(k for k in set(expected) & set(found) if expected[k] != found[k])
    if missing or unexpected or wrong:
        where = files[0] if len(files) == 1 else folder
        parts = [f"{len(missing)} missing keys ({', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''})"] if missing else []
        parts += [f"{len(unexpected)} unexpected keys ({', '.join(unexpected[:4])})"] if unexpected else []
        parts += [f"other shapes for {', '.join(f'{k} {found[k]} (needs {expected[k]})' for k in wrong[:3])}"] if wrong else []
        raise MittyConfigError(f"{where}: not the weights of this {cls.__name__}: {'; '.join(parts)}")
    return cls.from_pretrained(folder)


def parameter_count(comps: MittyComponents) -> dict[str, int]:
    count = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    return {"transformer": count(comps.transformer), "text_encoder": count(comps.text_encoder), "codec": count(comps.codec)
            + sum(b.numel() for b in comps.codec.buffers())}
